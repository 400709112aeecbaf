# A program of your own on softgait's libraries, built against an installed softgait:
#   cmake --install build --prefix $HOME/softgait
#   cmake -S examples/cpp -B walk-build -DCMAKE_PREFIX_PATH=$HOME/softgait && cmake --build walk-build
#   walk-build/walk robot.bundle 3 low 8000
cmake_minimum_required(VERSION 3.25)
project(softgait_walk LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)

find_package(softgait 0.1 REQUIRED)
add_executable(walk walk.cpp)
target_link_libraries(walk PRIVATE softgait::evolve)
