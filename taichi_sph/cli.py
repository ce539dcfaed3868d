"""``taichi-sph``: run a scene, or re-render a saved run.

    taichi-sph run SCENE [scene flags...]     (SCENE: wave_bar_1d, soil_column_1d, ground_2d, slope_collapse,
                                               granular_collapse)
    taichi-sph run MODEL.toml [--dp DP] [--no-render] [--out DIR]
                                              (a 2D structure from a model file, see the README)
    taichi-sph check MODEL.toml [--out PNG]   (validate a model file and draw it, no run)
    taichi-sph render RUN.h5 [--field F] [--out VIDEO.mp4] [--fps N] [--renderer pyvista|ggui]
    taichi-sph fields RUN.h5                  (list the fields a run can be coloured by)
    taichi-sph fos slope_collapse [scene flags] [--lower 1 --upper 3 --tol 0.01 --window 4]
                                              (factor of safety by strength reduction -> OUT/fos.json)
    taichi-sph yield-acc slope_collapse [scene flags] [--lower 0 --upper 1 --tol 0.01]
                                              (pseudo-static yield acceleration -> OUT/yield_acc.json)
    taichi-sph sweep SWEEP.toml [--retry-failed] [--address tcp://HOST:8786] [--workers N] [--list]
                                              (records x intensities x soil samples on a Dask
                                               cluster -> DIR/results.parquet, fragility, report)
"""
import argparse
import importlib
import sys

from .errors import TaichiSPHError
from .runner import cli_main

SCENES = ("wave_bar_1d", "soil_column_1d", "ground_2d", "slope_collapse", "granular_collapse")


def _render(argv):
    from .render import render_run
    p = argparse.ArgumentParser(prog="taichi-sph render")
    p.add_argument("run", help="a run file (HDF5) written by a scene")
    p.add_argument("--field", default="plastic_strain")
    p.add_argument("--out", default=None, help="video path (default: beside the run, <run>_<field>.mp4)")
    p.add_argument("--fps", type=int, default=20)
    p.add_argument("--renderer", default="pyvista")
    a = p.parse_args(argv)
    out = a.out or a.run.rsplit(".", 1)[0] + f"_{a.field}.mp4"
    path = render_run(a.run, out, field=a.field, fps=a.fps, renderer=a.renderer, progress=True)
    print(f"wrote {path}")
    return 0


def _fields(argv):
    from .io import read_run
    from .render import available_fields
    if len(argv) != 1:
        raise TaichiSPHError("usage: taichi-sph fields RUN.h5")
    print("\n".join(available_fields(read_run(argv[0]))))
    return 0


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv else 2
    cmd, rest = argv[0], argv[1:]
    if cmd == "run" and rest and rest[0].endswith(".toml"):
        from .scenes import model_2d
        return model_2d.main(rest)
    if cmd == "check":
        from .scenes import model_2d
        return model_2d.check_main(rest)
    if cmd == "run":
        if not rest or rest[0] not in SCENES:
            what = f"unknown scene {rest[0]!r}" if rest else "taichi-sph run needs a scene"
            print(f"error: {what}; choose one of {', '.join(SCENES)}", file=sys.stderr)
            return 2
        mod = importlib.import_module(f"taichi_sph.scenes.{rest[0]}")
        return mod.main(rest[1:])
    if cmd == "render":
        return cli_main(_render, rest)
    if cmd == "fields":
        return cli_main(_fields, rest)
    if cmd == "sweep":
        from . import sweep
        return sweep.main(rest)
    if cmd in ("fos", "yield-acc"):
        from . import stability
        return cli_main(stability.fos_main if cmd == "fos" else stability.yield_acc_main, rest)
    print(f"error: unknown command {cmd!r}; use run, check, render, fields, fos, yield-acc or sweep",
          file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
