"""How often a button truly seated is read seated, when perception is the oracle with pose noise: the
floor under bench/solve.py's noise rows.

The insert's effect is REFERENCE's seated test (`perception.scene.SceneManager`: along the slot axis
within 3 mm of the seat, tilt within 5 degrees of the slot's axis). The oracle adds noise of sigma N mm
to every position coordinate and N degrees to every rotation, the board's as well as the button's, and a
slot 50 mm from the board's centre moves with the board's turn, so the seat's height is as uncertain as
the button's. A task is judged from each insert's perceived effects and re-planned from the state seen,
and a seated button read unseated stands 6 mm above the table, where the state gives it no place at
all: no taught skill can pick it, and the task ends unsolvable with the button where it belongs.

Usage: python bench/seated_noise.py [--scenes 20] [--noise 0.5 1 2 3] [--looks 200] [--workers 1] [--resume]
Each scene (`app.scene.random_scene` seed i, every button in a slot) is settled once; each noise level
then takes `--looks` oracle looks (seeds 0..looks-1, as bench/solve.py seeds its oracle per episode) and
counts, for every button the noiseless oracle reads seated, the looks that read it seated, and of the
others which test failed. Writes `bench/results/seated_noise.json`. About 2 s a scene at the defaults
(30 s for the 20 scenes, one worker).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import machine, parser, run_scenes, write_json  # noqa: E402

CAUSES = ("axial", "tilt", "lateral", "double_check")


class Work:
    """One scene's looks at every noise level (picklable for the worker processes)."""

    def __init__(self, noises: tuple[float, ...], looks: int):
        self.noises, self.looks = noises, looks

    def __call__(self, seed: int) -> dict:
        from app.cell import Cell
        from app.executor import observe
        from app.scene import random_scene
        from domains.buttons.catalogue import BOARDS, BUTTONS, slot_board
        from domains.objects import seat_error
        from perception.oracle import OraclePerception
        from perception.scene import DEFAULT_THRESHOLD, SEATED_LATERAL, SEATED_TILT, SceneManager

        with Cell(random_scene(seed, allow_side=False, slot_probability=1.0)) as cell:
            obs = observe(cell, with_image=False)
            manager = SceneManager(obs.inventory)
            truth = manager.state(OraclePerception().perceive(obs, cell))
            seated = {a.args[0]: a.args[1] for a in truth if a.predicate == "is_button_in_slot"}
            levels = {}
            for noise in self.noises:
                read = {b: 0 for b in seated}
                causes = {b: dict.fromkeys(CAUSES, 0) for b in seated}
                for look in range(self.looks):
                    dets = OraclePerception(noise, noise, seed=look).perceive(obs, cell)
                    state = {(a.args[0], a.args[1]) for a in manager.state(dets) if a.predicate == "is_button_in_slot"}
                    poses = {d.name: d.pose for d in dets}
                    for button, slot in seated.items():
                        if (button, slot) in state:
                            read[button] += 1
                            continue
                        board = slot_board(slot).name
                        err = seat_error(BUTTONS[button], poses[button], BOARDS[board].slot_poses(poses[board])[slot])
                        if abs(err.axial) >= DEFAULT_THRESHOLD["seated"]:
                            causes[button]["axial"] += 1
                        elif err.tilt > SEATED_TILT:
                            causes[button]["tilt"] += 1
                        elif err.lateral >= SEATED_LATERAL:
                            causes[button]["lateral"] += 1
                        else:  # within the test, but the slot or the button picked another as nearest
                            causes[button]["double_check"] += 1
                levels[str(noise)] = {"read_seated": read, "causes": causes}
        return {"seed": seed, "seated": seated, "looks": self.looks, "levels": levels}


def summarise(records: list[dict], noises: tuple[float, ...]) -> dict:
    out = {}
    for noise in noises:
        key = str(noise)
        buttons = [(r["looks"], r["levels"][key]) for r in records]
        looked = sum(n * len(level["read_seated"]) for n, level in buttons)
        read = sum(sum(level["read_seated"].values()) for _, level in buttons)
        causes = {c: sum(sum(b[c] for b in level["causes"].values()) for _, level in buttons) for c in CAUSES}
        p = read / looked if looked else None
        out[key] = {
            "read_seated": p,
            "looks": looked,
            "unseated_by": causes,
        }
    return out


def main() -> None:
    p = parser(__doc__.splitlines()[0], scenes=20)
    p.add_argument("--noise", type=float, nargs="+", default=[0.5, 1.0, 2.0, 3.0], help="oracle sigmas, mm and deg")
    p.add_argument("--looks", type=int, default=200, help="oracle looks per scene and noise level (default 200)")
    args = p.parse_args()
    noises = tuple(args.noise)
    records = run_scenes(
        "seated_noise", Work(noises, args.looks), range(args.scenes), args.workers, args.resume, args.out
    )
    result = {
        "benchmark": "seated_noise",
        "levels": summarise(records, noises),
        "buttons": sum(len(r["seated"]) for r in records),
        "config": {"scenes": args.scenes, "noise": list(noises), "looks": args.looks, "workers": args.workers},
        "machine": machine(),
    }
    write_json(args.out / "seated_noise.json", result)
    for key, level in result["levels"].items():
        causes = ", ".join(f"{c} {n}" for c, n in level["unseated_by"].items())
        print(
            f"noise {key} mm/deg: read seated {100 * level['read_seated']:.1f} % of {level['looks']} looks; "
            f"unseated by {causes}"
        )


if __name__ == "__main__":
    main()
