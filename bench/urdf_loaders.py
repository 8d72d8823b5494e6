"""Which URDF library telearm loads robots with: install size, import + load time, FK speed, licence.

    .venv/bin/python bench/urdf_loaders.py --base /tmp/v-core --venv yourdfpy=/tmp/v-yourdfpy \
        --venv pin=/tmp/v-pin --venv urchin=/tmp/v-urchin [--urdf robots/poppy_humanoid/Poppy_Humanoid.URDF] \
        [--repeat 5] [--json out.json] [--results docs/kinematics.md]

Each ``--venv NAME=DIR`` is a virtual environment holding that library (``python -m venv DIR && DIR/bin/pip
install NAME``); ``--base DIR`` one holding telearm's core dependencies only (numpy, scipy, pyserial,
matplotlib, mcap). Install size is what the library adds on top of the core, counted from the installed files
of every distribution its environment has and the base does not. Import + load is a fresh interpreter importing
the library and loading the URDF without meshes (median of --repeat runs); FK is the pose of both forearm links
for 1000 random arm configurations through the library's own API (ours: ``ArmChain.fk`` on the same poses,
one vectorised call). Timings are wall-clock on a shared machine: compare rows of one run, not across runs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "robots" / "poppy_humanoid" / "Poppy_Humanoid.URDF"
ARM_JOINTS = [f"{s}_{j}" for s in "rl" for j in ("shoulder_y", "shoulder_x", "arm_z", "elbow_y")]

SIZES = r"""
import importlib.metadata as md, json, os
out = {}
for d in md.distributions():
    total = 0
    for f in d.files or []:
        p = d.locate_file(f)
        try:
            total += os.path.getsize(p)
        except OSError:
            pass
    out[d.metadata["Name"].lower().replace("_", "-")] = total
print(json.dumps(out))
"""

LOAD = {
    "yourdfpy": (
        "import yourdfpy; r = yourdfpy.URDF.load({urdf!r}, load_meshes=False, load_collision_meshes=False)"
    ),
    "pin": "import pinocchio as pin; m = pin.buildModelFromUrdf({urdf!r})",
    "urchin": "import urchin; r = urchin.URDF.load({urdf!r}, lazy_load_meshes=True)",
}

FK = {
    "yourdfpy": """
import yourdfpy
r = yourdfpy.URDF.load(URDF, load_meshes=False, load_collision_meshes=False)
names = list(r.actuated_joint_names)
idx = [names.index(j) for j in ARM]
def run():
    cfg = np.zeros(len(names))
    for q in Q:
        cfg[idx] = q
        r.update_cfg(cfg)
        r.get_transform("r_forearm"); r.get_transform("l_forearm")
""",
    "pin": """
import pinocchio as pin
m = pin.buildModelFromUrdf(URDF); d = m.createData()
idx = [m.joints[m.getJointId(j)].idx_q for j in ARM]
fr = [m.getFrameId("r_forearm"), m.getFrameId("l_forearm")]
def run():
    cfg = pin.neutral(m)
    for q in Q:
        cfg[idx] = q
        pin.forwardKinematics(m, d, cfg)
        pin.updateFramePlacement(m, d, fr[0]); pin.updateFramePlacement(m, d, fr[1])
""",
    "urchin": """
import urchin
r = urchin.URDF.load(URDF, lazy_load_meshes=True)
def run():
    cfgs = {j: Q[:, k] for k, j in enumerate(ARM)}
    r.link_fk_batch(cfgs=cfgs, links=["r_forearm", "l_forearm"])
""",
}

FK_HARNESS = """
import json, time, numpy as np
URDF = {urdf!r}; ARM = {arm!r}
Q = np.random.default_rng(0).uniform(-1.0, 1.0, size=(1000, len(ARM)))
{body}
run()
best = min((lambda t0: (run(), time.perf_counter() - t0)[1])(time.perf_counter()) for _ in range({repeat}))
print(json.dumps({{"fk_us_per_pose": best / len(Q) * 1e6}}))
"""


def _json(python: str, code: str) -> dict[str, Any]:
    out = subprocess.run([python, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def _load_seconds(python: str, name: str, urdf: str, repeat: int) -> float:
    code = (
        "import time; t0 = time.perf_counter()\n"
        + LOAD[name].format(urdf=urdf)
        + ("\nimport json; print(json.dumps({'s': time.perf_counter() - t0}))")
    )
    times = sorted(float(_json(python, code)["s"]) for _ in range(repeat))
    return times[len(times) // 2]


def _licence(python: str, name: str) -> str:
    code = (
        f"import importlib.metadata as md, json; m = md.distribution({name!r}).metadata; "
        "c = [x.split('::')[-1].strip() for x in (m.get_all('Classifier') or []) if x.startswith('License')]; "
        "print(json.dumps({'l': m.get('License-Expression') or (c[0] if c else m.get('License'))}))"
    )
    return str(_json(python, code)["l"])


def _ours(urdf: str, repeat: int) -> float:
    """Our own FK of both arms on the same 1000 poses (one vectorised call per arm), microseconds per pose."""
    import time

    import numpy as np

    from telearm.kinematics import load_robot_model

    model = load_robot_model(Path(urdf).parent / "poppy.toml")
    Q = np.random.default_rng(0).uniform(-1.0, 1.0, size=(1000, 4))
    best = 1e9
    for _ in range(repeat):
        t0 = time.perf_counter()
        for arm in model.arms.values():
            arm.fk(Q)
        best = min(best, time.perf_counter() - t0)
    return best / len(Q) * 1e6


def _row(name: str, python: str, base: dict[str, int], urdf: str, repeat: int) -> dict[str, object]:
    sizes = _json(python, SIZES)
    added = {k: v for k, v in sizes.items() if k not in base and k not in ("pip", "setuptools")}
    fk = _json(python, FK_HARNESS.format(urdf=urdf, arm=ARM_JOINTS, body=FK[name], repeat=repeat))
    version = f"import importlib.metadata as md, json; print(json.dumps({{'v': md.version({name!r})}}))"
    return {
        "library": name,
        "version": _json(python, version)["v"],
        "licence": _licence(python, name),
        "added_mb": sum(added.values()) / 1e6,
        "added_dists": len(added),
        "import_load_s": _load_seconds(python, name, urdf, repeat),
        "fk_us_per_pose": fk["fk_us_per_pose"],
    }


COLUMNS = [
    ("library", "<44", ""), ("version", ">8", ""), ("licence", ">13", ""), ("added_mb", ">8", ".1f"),
    ("added_dists", ">11", ""), ("import_load_s", ">14", ".3f"), ("fk_us_per_pose", ">14", ".2f"),
]  # fmt: skip


def markdown(rows: list[dict[str, object]]) -> str:
    """docs/kinematics.md's table: one row per library, then telearm's own FK on the same poses."""
    lines = [
        "| library | version | licence | adds (on telearm's core) | import + load | library FK |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        fk = f"{r['fk_us_per_pose']:.1f} us/pose"
        if "version" not in r:
            lines.append(f"| {r['library']} | | | | | {fk} |")
            continue
        adds = f"{r['added_mb']:.1f} MB, {r['added_dists']} distributions"
        cells = [r["library"], r["version"], r["licence"], adds, f"{r['import_load_s']:.3f} s", fk]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines)


def write_results(path: Path, rows: list[dict[str, object]], command: str) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from doc_sections import this_machine, write_generated

    heading = "## Which URDF library"
    write_generated(path, "bench/urdf_loaders.py", command, this_machine(), markdown(rows), heading)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--venv", action="append", default=[], help="NAME=DIR, a venv holding library NAME")
    ap.add_argument("--base", help="a venv with telearm's core dependencies only (default: this interpreter's)")
    ap.add_argument("--urdf", default=str(URDF))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", help="also write the rows here")
    ap.add_argument("--results", help="rewrite this script's table in this markdown file (docs/kinematics.md)")
    args = ap.parse_args(argv)
    base = _json(str(Path(args.base) / "bin" / "python") if args.base else sys.executable, SIZES)
    rows = []
    for spec in args.venv:
        name, _, d = spec.partition("=")
        if name not in LOAD:
            ap.error(f"unknown library {name!r}; known: {', '.join(LOAD)}")
        rows.append(_row(name, str(Path(d) / "bin" / "python"), base, args.urdf, args.repeat))
    if (Path(args.urdf).parent / "poppy.toml").exists():
        rows.append({"library": "telearm `ArmChain.fk` (both arms, vectorised)",
                     "fk_us_per_pose": _ours(args.urdf, args.repeat)})  # fmt: skip
    print(" ".join(f"{key:{align}}" for key, align, _ in COLUMNS))
    for r in rows:
        print(" ".join(f"{r[key]:{align}{fmt}}" if key in r else f"{'':{align}}" for key, align, fmt in COLUMNS))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    if args.results:
        command = "python bench/urdf_loaders.py " + " ".join(argv if argv is not None else sys.argv[1:])
        write_results(Path(args.results), rows, command)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
