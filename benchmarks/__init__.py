"""hopperpin's benchmark suite: ``python -m benchmarks [--quick] [--only ...] [--out PATH]``.

Sections, each a module with ``run(settings)``: :mod:`~benchmarks.bench_paper` (the
paper's 10 s against MuJoCo's C loop, a physics step against Pinocchio's ABA),
:mod:`~benchmarks.bench_accuracy` (the hip's 1 mm target, from
:mod:`benchmarks.convergence_study`), :mod:`~benchmarks.bench_batch` (256 hoppers against
``mujoco.rollout``, and the cost against N and threads), :mod:`~benchmarks.bench_callbacks`
(Python controllers in the compiled engine), :mod:`~benchmarks.bench_pinocchio`
(``crba``, ``rnea``, ``aba`` from Python against the robot's size),
:mod:`~benchmarks.bench_dynamics` (the :mod:`hopperpin.robot.dynamics` wrappers against raw
Pinocchio), :mod:`~benchmarks.bench_memory` (the preallocated log) and
:mod:`~benchmarks.bench_startup` (``import hopperpin``, ``hopperpin info``). The MuJoCo
model of the same hopper: :mod:`~benchmarks.mujoco_peer`. Shared timing and statistics:
:mod:`~benchmarks.common`. Results and findings: ``docs/benchmarks.md``.
"""
