"""Where the time of a Lagrangian slope step goes: Taichi's kernel profiler over N steps.

    python benchmarks/profile_slope.py [--dp 0.25] [--steps 200] [--precision f32] [--threads 2]
    python benchmarks/profile_slope.py --no-profiler --steps 400 --repeats 3   # plain timing

With ``--no-profiler`` it times ``--repeats`` windows of ``--steps`` steps (``ti.sync()`` at both
ends) in one process and prints particle-steps/s for each: the run-to-run spread on a shared
machine shows between the windows.
"""
import argparse
import time


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dp", type=float, default=0.25)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--precision", default="f32")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("--no-profiler", action="store_true")
    p.add_argument("--pair-lists", action="store_true",
                   help="keep W / grad W per pair each step (the old step, for comparison)")
    p.add_argument("--softening", default="nonlocal",
                   help="the softening law (nonlocal, paper or none), for A/B of its cost")
    p.add_argument("--no-uniform-constants", action="store_true",
                   help="read mass, density and volume per particle (the old step)")
    a = p.parse_args(argv)
    from taichi_sph import backend
    backend.init("cpu", a.threads, a.precision, kernel_profiler=not a.no_profiler)
    import taichi as ti
    from taichi_sph.config import SlopeConfig
    from taichi_sph.scenes.slope_collapse import build, shaking_motion
    cfg = SlopeConfig(dp=a.dp, render=False, pair_lists=a.pair_lists, softening=a.softening)
    m = build(cfg, shaking_motion(cfg), uniform_constants=not a.no_uniform_constants)
    s, dt = m["solver"], m["dt"]
    t0 = time.perf_counter()
    s.step(dt)
    ti.sync()
    compile_s = time.perf_counter() - t0
    for _ in range(a.warmup):
        s.step(dt)
    ti.sync()
    if not a.no_profiler:
        ti.profiler.clear_kernel_profiler_info()
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        for _ in range(a.steps):
            s.step(dt)
        ti.sync()
        wall = time.perf_counter() - t0
        print(f"{m['n']} particles, {a.steps} steps, {a.threads} threads, {a.precision}: "
              f"{wall / a.steps * 1e3:.2f} ms/step, {m['n'] * a.steps / wall:.3g} "
              f"particle-steps/s (compile {compile_s:.1f} s)", flush=True)
    if not a.no_profiler:
        ti.profiler.print_kernel_profiler_info()


if __name__ == "__main__":
    main()
