"""The `teachcell` command line; each subcommand is a thin layer over the library."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from app.scene import SceneError, load_scene, random_scene


def _scene(args):
    return load_scene(args.scene) if args.scene else random_scene(args.seed)


def cmd_cell(args) -> int:
    import cv2

    from app.cell import Cell

    scene = _scene(args)
    with Cell(scene, gui=args.gui) as cell:
        print(f"cell: scene seed {scene.seed}, objects: {', '.join(cell.bodies)}")
        for name in cell.bodies:
            from domains import pose as P

            print(f"  {name:14s} {P.describe(cell.pose(name))}")
        if args.snapshot:
            out = Path(args.snapshot)
            out.parent.mkdir(parents=True, exist_ok=True)
            frame = cell.render()
            tmp = out.with_name(out.stem + ".tmp" + out.suffix)
            cv2.imwrite(str(tmp), cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR))
            tmp.replace(out)
            print(f"snapshot: {out} ({frame.rgb.shape[1]}x{frame.rgb.shape[0]})")
        if args.save_scene:
            Path(args.save_scene).write_text(scene.to_yaml())
            print(f"scene: {args.save_scene}")
        if args.gui:
            input("GUI open; press Enter to close ")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="teachcell", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    def scene_args(p):
        p.add_argument("--seed", type=int, default=0, help="seed of the random scene (default 0)")
        p.add_argument("--scene", help="scene YAML file instead of a random scene")
        p.add_argument("--gui", action="store_true", help="open the pybullet window (default: headless)")

    p = sub.add_parser("cell", help="build a scene and optionally write the camera image")
    scene_args(p)
    p.add_argument("--snapshot", help="write the cell camera's image (PNG) here")
    p.add_argument("--save-scene", help="write the scene description (YAML) here")
    p.set_defaults(func=cmd_cell)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except SceneError as exc:
        print(f"teachcell: error: {exc}", file=sys.stderr)
        return 2
