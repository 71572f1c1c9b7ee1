"""MJCF names used as API: every body, geom, site, joint and sensor the worker reads, in one place.

Everything else in the package reads the model through these names (resolved to ids once, at
construction), never through raw indices. Region names come from the catalog (``tactile.shared.core``).
"""

from __future__ import annotations

from typing import Final

HAND_ASSET_DIR: Final = "envs/assets/hand"
"""Directory of the Shadow Hand assets inside the installed ``gymnasium_robotics`` package."""
SCENE_FILE: Final = "manipulate_egg.xml"
"""The Gymnasium-Robotics scene the composition starts from (hand, floor, object, target)."""

HAND_PREFIX: Final = "robot0:"
"""Prefix of every hand body, joint, actuator and geom of the Gymnasium-Robotics hand."""
HAND_MOUNT_BODY: Final = "robot0:hand mount"
PALM_BODY: Final = "robot0:palm"

OBJECT_BODY: Final = "object"
OBJECT_GEOM: Final = "object"
OBJECT_HIDDEN_GEOM: Final = "object_hidden"
"""Visual-only inner geom of the stock egg; removed when the run's object is swapped in."""
OBJECT_HIDDEN_MATERIAL: Final = "material:hidden"
OBJECT_HIDDEN_TEXTURE: Final = "texture:hidden"
OBJECT_JOINT: Final = "object:joint"
OBJECT_SITE: Final = "object:center"

TARGET_BODY: Final = "target"
TARGET_GEOM: Final = "target"
TARGET_JOINT: Final = "target:joint"
"""Free joint of the stock target; removed, the target becomes a mocap body."""
TARGET_SITE: Final = "target:center"

FINGERTIP_BODIES: Final = (
    "robot0:ffdistal",
    "robot0:mfdistal",
    "robot0:rfdistal",
    "robot0:lfdistal",
    "robot0:thdistal",
)
"""Distal bodies whose frame origins are the observed fingertip positions (IsaacGymEnvs uses the
same five bodies in its `openai` observation)."""
FINGERTIP_SITES: Final = (
    "robot0:S_fftip",
    "robot0:S_mftip",
    "robot0:S_rftip",
    "robot0:S_lftip",
    "robot0:S_thtip",
)
"""OpenAI's fingertip marker sites (an alternative fingertip definition, about 2.6 cm further out)."""

MCP_FLEX_JOINTS: Final = ("robot0:FFJ2", "robot0:MFJ2", "robot0:RFJ2", "robot0:LFJ2")
"""The metacarpophalangeal flexion joints of the four fingers (the cupped start pose)."""

REGION_SITE_RGBA: Final = (0.9, 0.2, 0.2, 0.3)
REGION_SITE_GROUP: Final = 4

CONTACT_DATASPEC: Final = (1 << 0) | (1 << 1) | (1 << 2) | (1 << 4)
"""``data="found force torque pos"`` as the contact sensor's bit field."""
CONTACT_REDUCE_NETFORCE: Final = 3
CONTACT_SENSOR_WIDTH: Final = 10
"""Numbers per region sensor: found (1), force (3), torque (3), pos (3)."""

NUM_ACTIONS: Final = 20
WRENCH_DIM: Final = 6

ZERO_MARGIN_GEOMS: Final = ("robot0:V_thbase", "robot0:V_thhub")
"""Two 1 mm collision boxes of the thumb base that inherit margin 0.0005 from
``robot0:asset_class``. MuJoCo Warp's ``put_model`` refuses a non-zero margin on a pair that its
convex collider handles (MULTICCD/NATIVECCD), so the scene sets theirs to 0 for both backends:
their contacts (a fingertip curled onto the thumb hub) start at touch instead of 0.5 mm before;
the resting readings are unchanged (docs/gpu.md)."""
