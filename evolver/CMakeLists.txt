# The evolver, in five layers (docs/architecture.md), each a static library whose public headers sit
# in its own include/ folder, so that a layer sees the headers of the layers below it and no
# others: an upward include fails to compile (tests/evolver: Layers.*).
#   sim    the physics: the soft body model, the material, simulate() (the only user of Bullet)
#   ga     genome, GA, co-evolution, and the Problem / Evaluator interface they evaluate through
#   run    experiment settings, run folders and checkpoints, the thread and MPI evaluators
#   viz    replays, fitness plots, HTML reports
#   study  experiment tables, transfer between densities, fidelity of a bundle's densities
# softgait::evolve is all of them, for the CLI, the benchmarks and the tests.
set(SOFTGAIT_EVOLVE_LAYERS sim ga run viz study)
set(SOFTGAIT_EVOLVE_LAYERS ${SOFTGAIT_EVOLVE_LAYERS} PARENT_SCOPE)  # cmake/install.cmake

add_library(softgait_evolve_sim STATIC
  sim/material.cpp
  sim/modes.cpp
  sim/soft_body_model.cpp
  sim/voxel_robot.cpp
  sim/bullet_forces.cpp
  sim/block_matvec.cpp
  sim/block_cholesky.cpp
  sim/deformable_solvers.cpp
  sim/reference_solver.cpp
  sim/simulate.cpp
  sim/trajectory.cpp
)
target_link_libraries(softgait_evolve_sim
  PUBLIC softgait::bundle
  PRIVATE softgait_warnings PkgConfig::BULLET Eigen3::Eigen)
# The damping product's and factorisation's two code paths must round alike: no fused multiply-adds.
set_source_files_properties(sim/block_matvec.cpp sim/block_cholesky.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
# The damping assembly too; its per-tet kernel is a template inlined into scalar and AVX code, so
# the AVX argument-passing ABI (-Wpsabi) never applies.
set_source_files_properties(sim/bullet_forces.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-Wno-psabi")
# Bullet's CG template code warns (maybe-uninitialized) when inlined into the baseline solver.
set_source_files_properties(sim/reference_solver.cpp PROPERTIES COMPILE_OPTIONS "-Wno-maybe-uninitialized")

add_library(softgait_evolve_ga STATIC ga/genome.cpp ga/problem.cpp ga/ga.cpp ga/coevolution.cpp)
target_link_libraries(softgait_evolve_ga PUBLIC softgait_evolve_sim PRIVATE softgait_warnings softgait::json)

# The MPI back end: mpi.h is included by run/evaluator_mpi.cpp only.
add_library(softgait_evolve_run STATIC
  run/experiment.cpp
  run/evaluator.cpp
  run/evaluator_mpi.cpp
  run/checkpoint.cpp
  run/run_folder.cpp
  run/run.cpp
)
target_link_libraries(softgait_evolve_run PUBLIC softgait_evolve_ga
                      PRIVATE softgait_warnings softgait::json Threads::Threads MPI::MPI_CXX)

# Replays (renderer + ffmpeg), fitness plots (gnuplot), HTML reports.
add_library(softgait_evolve_viz STATIC viz/process.cpp viz/replay.cpp viz/replay_genome.cpp viz/plot.cpp viz/report.cpp)
target_link_libraries(softgait_evolve_viz PUBLIC softgait_evolve_run
                      PRIVATE softgait_warnings softgait::render softgait::json)

# Experiment tables (configurations x seeds under one budget, thesis Table 1), transfer between
# densities (ranks on each density against a reference), fidelity (how alike a bundle's densities
# behave: settled height, each muscle on the ground and free).
add_library(softgait_evolve_study STATIC
  study/experiment_table_spec.cpp study/experiment_table_plan.cpp study/experiment_table.cpp
  study/experiment_table_stats.cpp study/experiment_table_output.cpp study/transfer.cpp study/fidelity.cpp)
target_link_libraries(softgait_evolve_study PUBLIC softgait_evolve_viz PRIVATE softgait_warnings softgait::json)

foreach(layer IN LISTS SOFTGAIT_EVOLVE_LAYERS)
  target_include_directories(softgait_evolve_${layer} PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/${layer}/include>)
endforeach()

add_library(softgait_evolve INTERFACE)
add_library(softgait::evolve ALIAS softgait_evolve)
target_link_libraries(softgait_evolve INTERFACE softgait_evolve_study)

# Simulation benchmark (not a test): Bullet's untuned configuration against ours.
add_executable(softgait_bench_sim bench/bench_sim.cpp)
target_link_libraries(softgait_bench_sim PRIVATE softgait_evolve_ga softgait_warnings Eigen3::Eigen)

# Parallel-evaluation benchmark (not a test): evaluator overhead, 1 vs 2 threads / processes / MPI
# workers, time per density (docs/performance.md, "Parallel evaluation").
add_executable(softgait_bench_eval bench/bench_eval.cpp)
target_link_libraries(softgait_bench_eval PRIVATE softgait_evolve_run softgait_warnings)

add_executable(softgait-evolve cli/main.cpp)
target_link_libraries(softgait-evolve PRIVATE softgait::evolve CLI11::CLI11 softgait_warnings)
