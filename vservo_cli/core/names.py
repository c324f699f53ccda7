"""The words vservo writes in its tables: statuses and frame names, in one place.

Every module that sets or compares a status uses these constants, so that a new status is added
here, once, and a misspelt one is a NameError instead of a row that silently matches nothing.
"""

# The frames a displacement or a velocity is given in (section 2.3.3)
OBJECT, CAMERA, REFERENCE = "object", "camera", "reference"

# The servo laws: the paper's position-based one, image-based, and 2½-D (Malis et al. 1999)
PBVS, IBVS, HYBRID = "pbvs", "ibvs", "2.5d"
LAWS = (PBVS, IBVS, HYBRID)

# A frame's estimate (poses.csv, joints.csv, the servo's iterations)
OK = "ok"
TOO_FEW_POINTS, DEGENERATE, DIVERGED = "too-few-points", "degenerate", "diverged"
NO_POSE, UNREACHABLE, SINGULAR, NOT_CONVERGED = "no-pose", "unreachable", "singular", "not-converged"
POSE_STATUSES = (OK, TOO_FEW_POINTS, DEGENERATE, DIVERGED)
# The TF frames of the MCAP exports, unless named otherwise (or the source names its camera's)
CAMERA_FRAME, BASE_FRAME, TARGET_FRAME = "camera", "pantilt_base", "target"
NO_HEAD = "no-head"  # joints.csv: no head reading within --max-skew of the frame's stamp
BRANCH_JUMP = "branch-jump"  # joints.csv: the frame's q is another posture than the previous frame's

# A dot in a frame (tracks.csv)
TRACKED, PREDICTED, REACQUIRED, LOST, HIDDEN = "tracked", "predicted", "reacquired", "lost", "hidden"
UNTRACKED = "untracked"  # not followed (no camera to predict it): never written
MEASURED = (TRACKED, REACQUIRED)  # the dots a pose is computed from
DOT_STATUSES = (TRACKED, PREDICTED, REACQUIRED, LOST, HIDDEN)

# A closed-loop run (summary.json, results.csv); DIVERGED and UNREACHABLE end runs too
CONVERGED = "converged"  # a position task reached its last goal
DONE = "done"  # a velocity task followed its whole trajectory
TARGET_LOST = "target-lost"
JOINT_LIMIT = "joint-limit"
MAX_ITERATIONS = "max-iterations"
SUCCESS = (CONVERGED, DONE)

# How a run measures the dots (the report's runs.csv, its tables' .meta.json)
IMAGES = "images"  # rendered frames, the real tracker and pose
FEATURES = "features"  # the dots projected with pixel noise, known correspondence
