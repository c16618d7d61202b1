"""MLP case adapters in torch (paper 2 §3.3, Fig. 5, Table 1).

This is the only module of the project that imports torch; nothing imports
it at module level, so an Aibo agent (or the rule path of the NAO) never
loads torch.

Table 1: one hidden layer, 7-4-5 at Robot_Behaviors and 6-4-5 at
Robot_Primitives, tanh ("Tansh"), learning rate 0.1, momentum 0.7, trained
with backpropagation on the mapped IF-THEN rules down to an RMSE of 0.0001.
We train on the mapped rules of :func:`robot_agent.nao.rules.mapped_rules`
(inputs in [-1, 1], one-hot targets +-``target_value`` with tanh outputs),
minimising the classic backpropagation error ``1/2 sum_k (t_k - o_k)^2`` per
pattern, averaged over a mini-batch (``MlpSpec.batch_size`` patterns; 1
would be pure online backpropagation), with SGD, learning rate and momentum as in
Table 1.  Training stops at the target RMSE (over all outputs and patterns)
or after ``max_epochs``; of ``restarts`` initialisations (uniform in
+-1/sqrt(fan_in), drawn from the caller's numpy Generator) the one with the
fewest misclassified patterns, then the lowest RMSE, is kept.  The predicted
solution is the output with the largest activation.

``nao.toml [mlp] train_on = "cases"`` (our design, the shipped default) trains
the same topologies on leave-one-out pairs of the case memory instead
(:mod:`robot_agent.nao.pairs`): the targets are the cases' own solutions (the
physics oracle's labels), so the networks can differ from the rules.  Robot_Skill
then has a network too (5-4-3, beside Table 1's 7-4-5 and 6-4-5).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

torch.set_num_threads(1)  # tiny networks: threads only add overhead on the shared 2 cores

from .config import MlpSpec, NaoConfigError

FORMAT = "nao-mlp/1"


@dataclass(frozen=True)
class TrainReport:
    """How training went: epochs run, final RMSE, training accuracy, restarts tried."""

    epochs: int
    rmse: float
    train_accuracy: float
    restarts: int
    n_patterns: int


class Mlp(torch.nn.Module):
    def __init__(self, n_in: int, n_hidden: int, n_out: int):
        super().__init__()
        self.hidden = torch.nn.Linear(n_in, n_hidden)
        self.out = torch.nn.Linear(n_hidden, n_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.out(torch.tanh(self.hidden(x))))


def _init(net: Mlp, rng: np.random.Generator) -> None:
    with torch.no_grad():
        for layer in (net.hidden, net.out):
            bound = 1.0 / math.sqrt(layer.in_features)
            layer.weight.copy_(torch.from_numpy(rng.uniform(-bound, bound, tuple(layer.weight.shape))))
            layer.bias.copy_(torch.from_numpy(rng.uniform(-bound, bound, tuple(layer.bias.shape))))


class MlpAdapter:
    """A trained MLP for one level: mapped adaptation input -> index of the adapted solution."""

    def __init__(
        self, level: str, n_in: int, n_hidden: int, n_out: int, report: TrainReport | None = None,
        inputs: str = "qualitative",
    ):
        if min(n_in, n_hidden, n_out) < 1:
            raise NaoConfigError(f"MLP sizes must be >= 1, got {n_in}-{n_hidden}-{n_out}")
        self.level = level
        self.topology = (n_in, n_hidden, n_out)
        self.net = Mlp(n_in, n_hidden, n_out).double()
        self.net.eval()
        self.report = report
        self.inputs = inputs  #: how the features enter (robot_agent.nao.pairs.encode_case)

    # ------------------------------------------------------------ inference
    def outputs(self, x: np.ndarray) -> np.ndarray:
        """Output activations for a batch ``(n, n_in)`` or one vector ``(n_in,)``."""
        a = np.asarray(x, dtype=np.float64)
        single = a.ndim == 1
        a2 = a.reshape(1, -1) if single else a
        if a2.shape[1] != self.topology[0]:
            raise NaoConfigError(f"{self.level} MLP takes {self.topology[0]} inputs, got {a2.shape[1]}")
        with torch.no_grad():
            out = self.net(torch.from_numpy(np.ascontiguousarray(a2))).numpy()
        return out[0] if single else out

    def predict(self, x: np.ndarray) -> np.ndarray | int:
        """Index of the solution with the largest output (an int for one vector)."""
        out = self.outputs(x)
        return int(np.argmax(out)) if out.ndim == 1 else np.argmax(out, axis=1)

    # ------------------------------------------------------------ training
    @classmethod
    def train(
        cls,
        level: str,
        x: np.ndarray,
        y: np.ndarray,
        n_out: int,
        spec: MlpSpec,
        rng: np.random.Generator,
        *,
        progress: Callable[[int, int, float, float], None] | None = None,
        progress_every: int = 100,
    ) -> "MlpAdapter":
        """Train on mapped rules ``x`` (n, n_in) with solution indices ``y`` (n,).

        ``progress(restart, epoch, rmse, accuracy)`` is called every
        ``progress_every`` epochs and at the end of each restart.
        """
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.int64)
        if x.ndim != 2 or len(x) != len(y) or len(x) == 0:
            raise NaoConfigError(f"training data must be (n, n_in) with n labels, got {x.shape} and {y.shape}")
        if y.min() < 0 or y.max() >= n_out:
            raise NaoConfigError(f"labels must lie in [0, {n_out}), got [{y.min()}, {y.max()}]")
        tv = spec.target_value
        batch_size = spec.batch_size
        t = np.full((len(y), n_out), -tv)
        t[np.arange(len(y)), y] = tv
        xt, tt = torch.from_numpy(x), torch.from_numpy(t)
        best: tuple[int, float, MlpAdapter] | None = None
        for restart in range(spec.restarts):
            ad = cls(level, x.shape[1], spec.hidden, n_out)
            _init(ad.net, rng)
            ad.net.train()
            opt = torch.optim.SGD(ad.net.parameters(), lr=spec.learning_rate, momentum=spec.momentum)
            epoch, rmse, acc = 0, math.inf, 0.0
            for epoch in range(1, spec.max_epochs + 1):
                perm = torch.from_numpy(rng.permutation(len(y)))
                for s in range(0, len(y), batch_size):
                    idx = perm[s : s + batch_size]
                    opt.zero_grad()
                    err = 0.5 * ((ad.net(xt[idx]) - tt[idx]) ** 2).sum(dim=1).mean()
                    err.backward()
                    opt.step()
                if epoch % 10 == 0 or epoch == spec.max_epochs:
                    with torch.no_grad():
                        out = ad.net(xt)
                        rmse = float(torch.sqrt(((out - tt) ** 2).mean()))
                        acc = float((out.argmax(dim=1).numpy() == y).mean())
                    if progress is not None and epoch % progress_every == 0:
                        progress(restart, epoch, rmse, acc)
                    if rmse <= spec.target_rmse:
                        break
            ad.net.eval()
            if progress is not None:
                progress(restart, epoch, rmse, acc)
            wrong = int(round((1.0 - acc) * len(y)))
            if best is None or (wrong, rmse) < (best[0], best[1]):
                best = (wrong, rmse, ad)
                best_epochs = epoch
            if wrong == 0 and rmse <= spec.target_rmse:
                break
        assert best is not None
        wrong, rmse, ad = best
        ad.report = TrainReport(best_epochs, rmse, 1.0 - wrong / len(y), restart + 1, len(y))
        return ad

    # ------------------------------------------------------------ storage
    def to_json(self) -> dict:
        """Weights and topology as JSON-ready data (float64 values round-trip exactly)."""
        meta = {"format": FORMAT, "level": self.level, "topology": list(self.topology), "inputs": self.inputs}
        if self.report is not None:
            meta["report"] = dict(self.report.__dict__)
        meta["state_dict"] = {k: v.detach().cpu().numpy().tolist() for k, v in self.net.state_dict().items()}
        return meta

    def save(self, path: str | Path) -> None:
        """Save weights and topology to ``path`` (JSON, so it ships as package data like the cases)."""
        Path(path).write_text(json.dumps(self.to_json(), separators=(",", ":")), encoding="utf-8")

    @classmethod
    def from_json(cls, meta: dict, source: str = "<mlp>") -> "MlpAdapter":
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
            raise NaoConfigError(f"{source}: not a saved NAO MLP (format {got!r}, want {FORMAT!r})")
        try:
            rep = meta.get("report")
            ad = cls(meta["level"], *meta["topology"], report=TrainReport(**rep) if rep else None,
                     inputs=meta.get("inputs", "qualitative"))
            state = {k: torch.tensor(v, dtype=torch.float64) for k, v in meta["state_dict"].items()}
            ad.net.load_state_dict(state)
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise NaoConfigError(f"{source}: bad MLP weights: {exc}") from None
        ad.net.eval()
        return ad

    @classmethod
    def load(cls, path: str | Path) -> "MlpAdapter":
        p = Path(path)
        if not p.is_file():
            raise NaoConfigError(f"MLP weights {p} do not exist")
        try:
            meta = json.loads(p.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise NaoConfigError(f"{p}: not valid JSON: {exc}") from None
        return cls.from_json(meta, str(p))


def train_adapters(
    config,
    rules,
    rng: np.random.Generator,
    *,
    spec: MlpSpec | None = None,
    memory=None,
    geometry=None,
    progress: Callable[[str, int, int, float, float], None] | None = None,
    progress_every: int = 100,
) -> dict[str, MlpAdapter]:
    """Train one MLP per level whose adapter is ``mlp``.

    ``spec.train_on == "rules"``: on that level's mapped rules (§3.3).
    ``"cases"``: on the leave-one-out case pairs of ``memory``
    (:func:`robot_agent.nao.pairs.case_pairs`; our design), inputs as
    ``spec.inputs``.  The topology is Table 1's either way.
    """
    from .pairs import case_pairs
    from .rules import mapped_rules

    spec = spec if spec is not None else config.mlp
    if spec.train_on == "cases" and (memory is None or geometry is None):
        raise NaoConfigError("MLPs trained on case pairs need the case memory and the geometry")
    out: dict[str, MlpAdapter] = {}
    for lv in config.levels:
        if lv.adapter != "mlp":
            continue
        if spec.train_on == "cases":
            pr = case_pairs(memory, config, geometry, lv.name, spec.inputs)
            x, y = pr.x, pr.y
        else:
            m = mapped_rules(rules[lv.name], config)
            x, y = m.x, m.y
        cb = None
        if progress is not None:
            def cb(restart, epoch, rmse, acc, _lv=lv.name):
                progress(_lv, restart, epoch, rmse, acc)
        net = MlpAdapter.train(lv.name, x, y, len(lv.solutions), spec, rng, progress=cb, progress_every=progress_every)
        net.inputs = spec.inputs if spec.train_on == "cases" else "qualitative"
        out[lv.name] = net
    return out
