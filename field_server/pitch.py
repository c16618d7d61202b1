"""Pitch geometry derived from a :class:`team_runtime.specs.PitchSpec`.

Field frame (docs/design.md "Units and frames"): origin at the centre spot, x
towards the goal that blue attacks (the *+x goal*), y to the left of that.

* **Static collision geometry**: segments (walls of the four-legged field,
  goal boxes or nets, the SPL carpet border) and goal posts (circles).
  Four-legged league 2005: white walls on the field boundary with gaps at the
  goal mouths, each goal a box ``goals.depth`` deep behind the goal line.
  SPL: no walls (the referee handles the ball leaving the field); goals are
  posts with a net behind; the edge of the carpet is a low barrier so that
  nothing rolls away from the simulated world.
* **Landmarks** the cameras see: the two goals (a box of goal width plus posts
  by ``goals.height``) and the coloured beacons (vertical cylinders).
* **Rules geometry**: when the ball has scored (wholly over the goal line
  between the posts, SPL rules and 2005 rules alike) and when it is out.
"""

from __future__ import annotations

from dataclasses import dataclass

from team_runtime.specs import PitchSpec


@dataclass(frozen=True)
class Segment:
    a: tuple[float, float]
    b: tuple[float, float]
    kind: str  #: "wall", "net" or "border"


@dataclass(frozen=True)
class Post:
    x: float
    y: float
    radius: float


@dataclass(frozen=True)
class Landmark:
    """A static object for the cameras.

    ``shape`` is ``box`` (``length`` along x, ``width`` along y) or
    ``cylinder`` (``radius``); it spans heights ``z0 .. z1``.  ``side`` is
    +1 / -1 for the goals at +x / -x (0 for beacons); ``tag`` is the beacon tag.
    """

    kind: str  #: "goal" or "beacon"
    x: float
    y: float
    shape: str
    length: float
    width: float
    radius: float
    z0: float
    z1: float
    side: int
    tag: str


class FieldGeometry:
    """Static geometry and rules geometry of one pitch."""

    def __init__(self, pitch: PitchSpec):
        self.pitch = pitch
        L2, W2 = pitch.half_length, pitch.half_width
        g = pitch.goals
        gw2 = g.width / 2.0
        self.goal_half_width = gw2
        post_y = gw2 + g.post_radius  # inner post distance = goal width
        segs: list[Segment] = []
        posts: list[Post] = []
        for s in (1.0, -1.0):
            x_line, x_back = s * L2, s * (L2 + g.depth)
            goal_kind = "wall" if pitch.walls else "net"
            segs.append(Segment((x_back, -post_y), (x_back, post_y), goal_kind))
            segs.append(Segment((x_line, post_y), (x_back, post_y), goal_kind))
            segs.append(Segment((x_line, -post_y), (x_back, -post_y), goal_kind))
            posts.append(Post(x_line, post_y, g.post_radius))
            posts.append(Post(x_line, -post_y, g.post_radius))
        if pitch.walls:
            # boundary walls, with the goal mouths left open
            segs += [
                Segment((-L2, W2), (L2, W2), "wall"),
                Segment((-L2, -W2), (L2, -W2), "wall"),
                Segment((L2, post_y), (L2, W2), "wall"),
                Segment((L2, -W2), (L2, -post_y), "wall"),
                Segment((-L2, post_y), (-L2, W2), "wall"),
                Segment((-L2, -W2), (-L2, -post_y), "wall"),
            ]
        else:
            CL2, CW2 = pitch.carpet_length / 2.0, pitch.carpet_width / 2.0
            if CL2 < L2 + g.depth or CW2 < W2:
                raise ValueError(f"{pitch.source}: the carpet must enclose the field and the goals")
            segs += [
                Segment((-CL2, CW2), (CL2, CW2), "border"),
                Segment((-CL2, -CW2), (CL2, -CW2), "border"),
                Segment((CL2, -CW2), (CL2, CW2), "border"),
                Segment((-CL2, -CW2), (-CL2, CW2), "border"),
            ]
        self.segments: tuple[Segment, ...] = tuple(segs)
        self.posts: tuple[Post, ...] = tuple(posts)
        marks = [
            Landmark("goal", s * (L2 + g.depth / 2.0), 0.0, "box", g.depth, g.width + 2 * g.post_radius, 0.0, 0.0, g.height, int(s), "")
            for s in (1, -1)
        ]
        for b in pitch.beacons:
            marks.append(Landmark("beacon", b.x, b.y, "cylinder", 0.0, 0.0, b.radius, 0.0, b.height, 0, b.tag))
        self.landmarks: tuple[Landmark, ...] = tuple(marks)

    # ------------------------------------------------------------ rules

    def goal_side(self, x: float, y: float) -> int:
        """+1 when the ball (centre ``x, y``) is wholly behind the +x goal line between the posts, -1 for -x, else 0."""
        r = self.pitch.ball_radius
        if abs(y) < self.goal_half_width:
            if x > self.pitch.half_length + r:
                return 1
            if x < -self.pitch.half_length - r:
                return -1
        return 0

    def ball_out(self, x: float, y: float) -> str:
        """``"touch"`` / ``"goal_line"`` when the ball is wholly out of the field of play, else ``""``.

        A field with walls never has the ball out.  Call :meth:`goal_side` first: a goal is not out.
        """
        if self.pitch.walls:
            return ""
        r = self.pitch.ball_radius
        if abs(y) > self.pitch.half_width + r:
            return "touch"
        if abs(x) > self.pitch.half_length + r:
            return "goal_line"
        return ""

    def inside_field(self, x: float, y: float, margin: float = 0.0) -> bool:
        return abs(x) <= self.pitch.half_length + margin and abs(y) <= self.pitch.half_width + margin

    def opponent_goal(self, team: str) -> tuple[float, float]:
        """Centre of the goal line that ``team`` attacks."""
        return (self.pitch.opponent_goal_x(team), 0.0)
