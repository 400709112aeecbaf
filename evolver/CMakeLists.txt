# softgait::evolve: genome, GA, co-evolution, and the simulation (sim/, the only user of Bullet).
# Other parts append their sources with target_sources(softgait_evolve PRIVATE ...).
add_library(softgait_evolve STATIC
  sim/material.cpp
  sim/soft_body_model.cpp
  sim/voxel_robot.cpp
  sim/bullet_forces.cpp
  sim/block_matvec.cpp
  sim/block_cholesky.cpp
  sim/deformable_solvers.cpp
  sim/reference_solver.cpp
  sim/simulate.cpp
)
add_library(softgait::evolve ALIAS softgait_evolve)
target_include_directories(softgait_evolve PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(softgait_evolve
  PUBLIC softgait::bundle
  PRIVATE softgait_warnings PkgConfig::BULLET Eigen3::Eigen)

# The damping product's and factorisation's two code paths must round alike: no fused multiply-adds.
set_source_files_properties(sim/block_matvec.cpp sim/block_cholesky.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
# The damping assembly too; its per-tet kernel is a template inlined into scalar and AVX code, so
# the AVX argument-passing ABI (-Wpsabi) never applies.
set_source_files_properties(sim/bullet_forces.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-Wno-psabi")
# Bullet's CG template code warns (maybe-uninitialized) when inlined into the baseline solver.
set_source_files_properties(sim/reference_solver.cpp PROPERTIES COMPILE_OPTIONS "-Wno-maybe-uninitialized")

# Simulation benchmark (not a test): Bullet's untuned configuration against ours.
add_executable(softgait_bench_sim bench/bench_sim.cpp)
target_link_libraries(softgait_bench_sim PRIVATE softgait::evolve softgait_warnings Eigen3::Eigen)

# Viewing tools (issue #7): replays (renderer + ffmpeg), fitness plots (gnuplot), HTML reports.
target_sources(softgait_evolve PRIVATE viz/process.cpp viz/replay.cpp viz/replay_genome.cpp viz/plot.cpp viz/report.cpp)
target_link_libraries(softgait_evolve PRIVATE softgait::render softgait::json)

# Genome, GA, co-evolution (ga/), experiment config, evaluators and the run folder (run/).
target_sources(softgait_evolve PRIVATE ga/genome.cpp ga/ga.cpp ga/coevolution.cpp
                                       run/evaluator.cpp run/experiment.cpp run/run.cpp
                                       run/checkpoint.cpp)
target_link_libraries(softgait_evolve PRIVATE softgait::json Threads::Threads)
# Experiment tables (issue #7): configurations x seeds under one budget, summarised (thesis Table 1).
target_sources(softgait_evolve PRIVATE run/experiment_table.cpp)
# Transfer between mesh densities ("One robot at every density"): ranks on each density vs a reference.
target_sources(softgait_evolve PRIVATE run/transfer.cpp)
# How alike a bundle's densities behave (settled height, each muscle on the ground and free).
target_sources(softgait_evolve PRIVATE run/fidelity.cpp)
# The MPI back end (issue #6): mpi.h is included by run/evaluator_mpi.cpp only.
target_sources(softgait_evolve PRIVATE run/evaluator_mpi.cpp)
target_link_libraries(softgait_evolve PRIVATE MPI::MPI_CXX)

# Parallel-evaluation benchmark (not a test): evaluator overhead, 1 vs 2 threads / processes / MPI
# workers, time per density (docs/performance.md, "Parallel evaluation").
add_executable(softgait_bench_eval bench/bench_eval.cpp)
target_link_libraries(softgait_bench_eval PRIVATE softgait::evolve softgait_warnings)

add_executable(softgait-evolve cli/main.cpp)
target_link_libraries(softgait-evolve PRIVATE softgait::evolve CLI11::CLI11 softgait_warnings)
