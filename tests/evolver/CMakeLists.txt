# Simulation (evolver/sim): fast checks by default; the 8000-step walk carries the label "slow"
# (ctest -LE slow skips it).
softgait_add_test(test_soft_body_model_sim SOURCES test_soft_body_model_sim.cpp LIBS softgait::evolve)
softgait_add_test(test_simulate_sim SOURCES test_simulate_sim.cpp LIBS softgait::evolve Eigen3::Eigen Threads::Threads)
softgait_add_test(test_walk_sim SOURCES test_walk_sim.cpp LIBS softgait::evolve Eigen3::Eigen LABELS slow)
# Viewing tools (evolver/viz): replays, fitness plots, HTML reports.
softgait_add_test(test_replay SOURCES test_replay.cpp LIBS softgait::evolve softgait::render softgait_stb Eigen3::Eigen)
# White-box test of the internal Bullet forces (evolver/sim is its include directory).
softgait_add_test(test_bullet_forces_sim SOURCES test_bullet_forces_sim.cpp LIBS softgait::evolve PkgConfig::BULLET Eigen3::Eigen)
target_include_directories(test_bullet_forces_sim PRIVATE ${PROJECT_SOURCE_DIR}/evolver/sim)
# Convergence of the elastic model under refinement: finite-difference checks and a cantilever
# against Euler-Bernoulli at five densities (white-box, like test_bullet_forces_sim).
softgait_add_test(test_modes_sim SOURCES test_modes_sim.cpp LIBS softgait::evolve)
softgait_add_test(test_elastic_convergence_sim SOURCES test_elastic_convergence_sim.cpp LIBS softgait::evolve PkgConfig::BULLET Eigen3::Eigen)
target_include_directories(test_elastic_convergence_sim PRIVATE ${PROJECT_SOURCE_DIR}/evolver/sim)
# Genome, GA, co-evolution and run folder (evolver/ga, evolver/run, the softgait-evolve CLI).
softgait_add_test(test_genome SOURCES test_genome.cpp LIBS softgait::evolve)
softgait_add_test(test_ga SOURCES test_ga.cpp LIBS softgait::evolve)
softgait_add_test(test_coevolution SOURCES test_coevolution.cpp LIBS softgait::evolve softgait::json)
softgait_add_test(test_plot SOURCES test_plot.cpp LIBS softgait::evolve softgait_stb)
softgait_add_test(test_run SOURCES test_run.cpp LIBS softgait::evolve softgait::json)
add_dependencies(test_run softgait-evolve)
target_compile_definitions(test_run PRIVATE SOFTGAIT_EVOLVE_EXE="$<TARGET_FILE:softgait-evolve>")
# The MPI back end through real `mpirun -np 3` launches of softgait-evolve (issue #6).
softgait_add_test(test_mpi SOURCES test_mpi.cpp LIBS softgait::evolve softgait::json)
add_dependencies(test_mpi softgait-evolve)
target_compile_definitions(test_mpi PRIVATE SOFTGAIT_EVOLVE_EXE="$<TARGET_FILE:softgait-evolve>"
                                            SOFTGAIT_MPIEXEC="${MPIEXEC_EXECUTABLE}")
softgait_add_test(test_report SOURCES test_report.cpp LIBS softgait::evolve softgait::render softgait_stb)
# The same file's headless-chromium check (skips without /usr/bin/chromium).
softgait_add_test(test_report_browser SOURCES test_report.cpp LIBS softgait::evolve softgait::render softgait_stb
                  LABELS browser)
target_compile_definitions(test_report_browser PRIVATE SOFTGAIT_BROWSER_TEST=1)
# The shipped robot's CGAL meshes (assets/quadruped): a fixture builds its bundle with softgait-author
# once; test_quadruped_sim reads it (low, medlow, med), the med walk carries the label "slow". The
# same fixture builds it calibrated per tet and meshed whole beside it (quadruped-tet.bundle), for
# the tests of Bullet's contact on the per-tet body (the defaults before the nodal element, the
# Coulomb contact and the mirrored mesh): the meshes their scenarios were found on.
if(TARGET softgait-author)
  add_test(NAME make_quadruped_bundle
           COMMAND softgait-author build ${PROJECT_SOURCE_DIR}/assets/quadruped/quadruped.spec.json
                   -o ${CMAKE_BINARY_DIR}/quadruped.bundle --no-previews)
  set_tests_properties(make_quadruped_bundle PROPERTIES FIXTURES_SETUP quadruped_bundle)
  add_test(NAME make_quadruped_tet_bundle
           COMMAND softgait-author build ${PROJECT_SOURCE_DIR}/assets/quadruped/quadruped.spec.json
                   -o ${CMAKE_BINARY_DIR}/quadruped-tet.bundle --no-previews --elasticity tet --mesh-symmetry whole)
  set_tests_properties(make_quadruped_tet_bundle PROPERTIES FIXTURES_SETUP quadruped_bundle)
  foreach(t test_quadruped_sim test_quadruped_walk_sim)
    add_executable(${t} ${t}.cpp)
    target_link_libraries(${t} PRIVATE softgait::evolve Eigen3::Eigen softgait_warnings GTest::gtest GTest::gtest_main)
  endforeach()
  target_link_libraries(test_quadruped_sim PRIVATE softgait::author)  # the calibration's static solve, checked against the simulation
  gtest_discover_tests(test_quadruped_sim DISCOVERY_TIMEOUT 60 PROPERTIES FIXTURES_REQUIRED quadruped_bundle
                       ENVIRONMENT SOFTGAIT_QUADRUPED_BUNDLE=${CMAKE_BINARY_DIR}/quadruped.bundle)
  gtest_discover_tests(test_quadruped_walk_sim DISCOVERY_TIMEOUT 60 PROPERTIES FIXTURES_REQUIRED quadruped_bundle
                       ENVIRONMENT SOFTGAIT_QUADRUPED_BUNDLE=${CMAKE_BINARY_DIR}/quadruped.bundle LABELS slow)
  # Golden values pinned across commits (tests/data/golden): the bundle, six trajectories, a short run.
  add_executable(test_golden_sim test_golden_sim.cpp)
  target_link_libraries(test_golden_sim PRIVATE softgait::evolve softgait::json Eigen3::Eigen softgait_warnings GTest::gtest GTest::gtest_main)
  target_include_directories(test_golden_sim PRIVATE ${PROJECT_SOURCE_DIR}/tests)  # test_util.h
  target_compile_definitions(test_golden_sim PRIVATE SOFTGAIT_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data"
                                                     SOFTGAIT_EVOLVE_EXE="$<TARGET_FILE:softgait-evolve>")
  gtest_discover_tests(test_golden_sim DISCOVERY_TIMEOUT 60 PROPERTIES FIXTURES_REQUIRED quadruped_bundle
                       ENVIRONMENT SOFTGAIT_QUADRUPED_BUNDLE=${CMAKE_BINARY_DIR}/quadruped.bundle)
endif()
# Crash-safe runs (issue #8): checkpoint integrity, full disk, diverging runs; SIGKILL at random
# moments. Both drive the softgait-evolve CLI and include the internal evolver/run/checkpoint.h.
foreach(t test_checkpoint test_kill)
  softgait_add_test(${t} SOURCES ${t}.cpp LIBS softgait::evolve softgait::json)
  add_dependencies(${t} softgait-evolve)
  target_compile_definitions(${t} PRIVATE SOFTGAIT_EVOLVE_EXE="$<TARGET_FILE:softgait-evolve>")
  target_include_directories(${t} PRIVATE ${PROJECT_SOURCE_DIR}/evolver/run)
endforeach()
# Experiment tables (issue #7): configurations x seeds on the voxel bundle; drives the library and the CLI.
softgait_add_test(test_experiment_table SOURCES test_experiment_table.cpp LIBS softgait::evolve softgait::json)
add_dependencies(test_experiment_table softgait-evolve)
target_compile_definitions(test_experiment_table PRIVATE SOFTGAIT_EVOLVE_EXE="$<TARGET_FILE:softgait-evolve>")
# Transfer between densities ("One robot at every density"): the library on the voxel bundle, and the CLI.
softgait_add_test(test_fidelity SOURCES test_fidelity.cpp LIBS softgait::evolve)
add_dependencies(test_fidelity softgait-evolve)
target_compile_definitions(test_fidelity PRIVATE SOFTGAIT_EVOLVE_EXE="$<TARGET_FILE:softgait-evolve>")
softgait_add_test(test_transfer SOURCES test_transfer.cpp LIBS softgait::evolve softgait::json)
add_dependencies(test_transfer softgait-evolve)
target_compile_definitions(test_transfer PRIVATE SOFTGAIT_EVOLVE_EXE="$<TARGET_FILE:softgait-evolve>")
# The evolver's layers (evolver/CMakeLists.txt): each one's probe includes a header of the layer
# above and must fail to compile for that reason. The probes are built on demand by the tests, one
# at a time (they run the build tool in this build tree).
foreach(probe "sim;ga;genome.h" "ga;run;evaluator.h" "run;viz;plot.h" "viz;study;transfer.h")
  list(GET probe 0 layer)
  list(GET probe 1 above)
  list(GET probe 2 header)
  add_library(layer_probe_${layer} OBJECT EXCLUDE_FROM_ALL layer_probe.cpp)
  target_link_libraries(layer_probe_${layer} PRIVATE softgait_evolve_${layer})
  target_compile_definitions(layer_probe_${layer} PRIVATE PROBE_HEADER="softgait/evolve/${header}")
  add_test(NAME Layers.${layer}CannotInclude${above}
           COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target layer_probe_${layer})
  set_tests_properties(Layers.${layer}CannotInclude${above} PROPERTIES
                       PASS_REGULAR_EXPRESSION "softgait/evolve/${header}: No such file or directory"
                       RESOURCE_LOCK build_tree)
endforeach()
