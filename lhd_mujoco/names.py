"""Every MJCF name and convention used from Python, defined once.

The LHD names are those of ``assets/lhd/lhd.xml``; the tunnel names are those every tunnel MJCF
(procedural or imported, ``meshes/<id>/tunnel.xml``) follows. A test checks that each name here
exists in the compiled model.
"""

from __future__ import annotations

# --- LHD bodies -----------------------------------------------------------------------------
REAR_FRAME = "rear_frame"
FRONT_FRAME = "front_frame"
BOOM = "boom"
BUCKET = "bucket"
BELL_CRANK = "bell_crank"
TILT_LINK = "tilt_link"
WHEEL_BODIES = ("front_left_wheel", "front_right_wheel", "rear_left_wheel", "rear_right_wheel")
LHD_BODIES = (REAR_FRAME, FRONT_FRAME, BOOM, BUCKET, BELL_CRANK, TILT_LINK, *WHEEL_BODIES)

# --- joints ---------------------------------------------------------------------------------
ROOT_JOINT = "root"
ARTICULATION_JOINT = "articulation"
BOOM_JOINT = "boom"
BUCKET_JOINT = "bucket"
BELL_CRANK_JOINT = "bell_crank"
TILT_LINK_JOINT = "tilt_link"
WHEEL_JOINTS = WHEEL_BODIES  # each wheel's hinge is named after its body

# --- geoms ----------------------------------------------------------------------------------
TYRE_GEOMS = ("front_left_tyre", "front_right_tyre", "rear_left_tyre", "rear_right_tyre")
TYRE_CLASS = "tyre"
VISUAL_CLASS = "visual"
COLLISION_CLASS = "collision"

# --- tendons, actuators, equality -----------------------------------------------------------
DRIVE_TENDON = "drive"
DIFFERENTIAL_TENDONS = ("front_differential", "rear_differential", "centre_differential")
LIFT_CYLINDER = "lift_cylinder"
TILT_CYLINDER = "tilt_cylinder"
DRIVE_ACTUATOR = "drive"
ARTICULATION_ACTUATOR = "articulation"
LIFT_ACTUATOR = "lift"
TILT_ACTUATOR = "tilt"
ACTUATORS = (DRIVE_ACTUATOR, ARTICULATION_ACTUATOR, LIFT_ACTUATOR, TILT_ACTUATOR)
ZBAR_LOOP = "zbar_loop"

# --- sites ----------------------------------------------------------------------------------
FRONT_AXLE_SITE = "front_axle"
REAR_AXLE_SITE = "rear_axle"
HINGE_SITE = "hinge"
REAR_END_SITE = "rear_end"
BUCKET_LIP_SITE = "bucket_lip"
LINK_END_SITE = "link_end"
BUCKET_LINK_SITE = "bucket_link"
LIFT_BASE_SITE = "lift_base"
LIFT_ROD_SITE = "lift_rod"
TILT_BASE_SITE = "tilt_base"
TILT_ROD_SITE = "tilt_rod"

# --- radar: one camera (the fan origin and orientation) and one rangefinder per radar ------
RADAR_FRONT = "radar_front"
RADAR_LEFT = "radar_left"
RADAR_RIGHT = "radar_right"
RADARS = (RADAR_FRONT, RADAR_LEFT, RADAR_RIGHT)
RADAR_CLASS = "radar"

# --- cameras ---------------------------------------------------------------------------------
#: Behind and above the rear frame, looking along the machine: where the viewers open.
CHASE_CAMERA = "chase"

# --- keyframes ------------------------------------------------------------------------------
HOME_KEY = "home"

# --- contact bits ---------------------------------------------------------------------------
LHD_CONTYPE, LHD_CONAFFINITY = 2, 1
TUNNEL_CONTYPE, TUNNEL_CONAFFINITY = 1, 2
#: In a composed scene with ``SimCfg.floor_piece`` the floor geoms get these bits, the machine
#: geoms that collide with the floor the conaffinity bit FLOOR_CONTYPE as well, and the long
#: boxes' floor pieces (``<box><FLOOR_PIECE_SUFFIX><i>``, contype 0) only that bit.
FLOOR_CONTYPE, FLOOR_CONAFFINITY = 4, 0
FLOOR_PIECE_SUFFIX = "_floorpiece"
#: ``SimCfg.tyre_planes``: tyre ``i``'s plane (a mocap body ``<TYRE_PLANE_PREFIX><i>`` of the
#: tunnel with the floor geom ``floor_<TYRE_PLANE_PREFIX><i>``) has contype
#: ``TYRE_PLANE_CONTYPE << i``.
TYRE_PLANE_PREFIX = "tyre_plane_"
TYRE_PLANE_CONTYPE = 8

# --- tunnel conventions (procedural and imported tunnels alike) -----------------------------
#: Collision geoms of the rock around the open space (convex hulls or boxes), invisible to rays.
TUNNEL_WALL_PREFIX = "wall_"
#: Collision geoms of the drivable floor; a wheel touching one of these is not a crash.
TUNNEL_FLOOR_PREFIX = "floor_"
#: In a composed scene an imported tunnel's height-field floor is on this static body (at the
#: origin) rather than on the world body with the wall hulls: MuJoCo then walks the walls'
#: bounding-volume tree without the field's box, which holds every machine body.
TUNNEL_FLOOR_BODY = "floor"
#: Non-colliding geoms the radar rays see (the scanned surface): geom group ``RADAR_GEOM_GROUP``.
TUNNEL_RADAR_PREFIX = "radar_"
TUNNEL_WALL_CLASS = "tunnel_wall"
TUNNEL_FLOOR_CLASS = "tunnel_floor"
TUNNEL_RADAR_CLASS = "tunnel_radar"
#: Geom group of the surfaces radar rays hit (the vehicle uses groups 2 and 3).
RADAR_GEOM_GROUP = 1
TUNNEL_COLLISION_GROUP = 3
