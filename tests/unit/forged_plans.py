"""The stepped block's committed sim_motion plan with setting 1 forged into the part, for the
contact-stop tests (tests/unit/test_sim_robot_contact.py: the in-process arm;
tests/system/test_ur_contact_stop.py: the UR emulator)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from planner.geometry import matrix_from_pose6
from planner.plan import content_digest

ROOT = Path(__file__).resolve().parents[2]
PLAN = ROOT / "config" / "plans" / "sim_motion" / "stepped_block.yaml"
TOP = (75.0, 100.0, 150.0)      # a point of the stepped block's top face (part frame, mm)


def forged_plan(tmp_path, base_T_part, keep_motion: bool) -> Path:
    """The checked plan with setting 1 forged: the flange straight down over the block's top face,
    the camera's front (tool z 60 mm) 30 mm into the block. ``keep_motion``: the motion record
    kept (viper run's gate passes: the model's digest), else removed (an unchecked plan)."""
    doc = yaml.safe_load(PLAN.read_text())
    if not keep_motion:
        del doc["model"]["motion"]
    x, y, z = (np.asarray(base_T_part[:3], float) + TOP).tolist()
    doc["settings"][1]["base_T_tcp"] = matrix_from_pose6([x, y, z + 60.0 - 30.0, 0.0, np.pi, 0.0]).tolist()
    doc["plan_digest"] = content_digest({k: v for k, v in doc.items() if k != "plan_digest"})
    p = tmp_path / "forged.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p
