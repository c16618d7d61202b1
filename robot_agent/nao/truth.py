"""Ground truth of the convention levels: Robot_Role and Robot_Behaviors (paper 2 §3, Fig. 3).

Roles and the behaviour decomposition are conventions of the team, not
physics, so their truth is a definition over the *true* situation:

* **role**: a robot inside its own goal area is the goalie; in its own half
  with the ball behind it (nearer the own goal), a defender; otherwise an
  attacker;
* **behaviour** (Fig. 3, the Goal-Score decomposition "consists of simple
  behaviors"): turn to face the ball when it is off to the side, approach
  it when it is not at the feet, align behind it towards the goal when not
  aligned, else kick.  ``search_ball`` is never the truth (the ball always
  exists); a controller picks it when its tracker has lost the ball.

Both use the qualitative features of ``nao.toml``, so a rule set that
encodes the convention can be exact on true features; what makes the
measured accuracy less than 100 % is the measurement (raw percepts or the
EKF).  The skill and the primitive have physical truth: see
:mod:`team_runtime.apps.experiments.nao_oracle`.
"""

from __future__ import annotations

from .config import NaoConfig
from .features import Geometry, Situation, qualitative


def true_role(s: Situation, config: NaoConfig, geo: Geometry) -> str:
    q = qualitative(s, config, geo, ("robot_zone", "ball_side"))
    if q["robot_zone"] == "own_goal_area":
        return "goalie"
    if q["robot_zone"] == "own_half" and q["ball_side"] == "behind":
        return "defender"
    return "attacker"


def true_behavior(s: Situation, config: NaoConfig, geo: Geometry) -> str:
    q = qualitative(s, config, geo, ("ball_dist", "ball_bearing", "alignment"))
    if q["ball_bearing"] != "ahead":
        return "face_ball"
    if q["ball_dist"] != "at":
        return "approach_ball"
    if q["alignment"] != "aligned":
        return "align_to_target"
    return "kick_ball"
