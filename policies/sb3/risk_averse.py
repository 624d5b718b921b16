"""A risk-averse QR-DQN: act and bootstrap on the CVaR of the learned return distribution.

``train.py --algo qrdqn-cvar`` (``policies/sb3/hyperparams/qrdqn-cvar.yml``: ``cvar_alpha`` is a
policy keyword, ``policy_kwargs={..., cvar_alpha: 0.25}``).
sb3-contrib's QR-DQN (Dabney et al. 2018) learns ``n_quantiles`` quantiles of every action's
return and acts greedily on their mean. :class:`CVaRQRDQN` ranks the actions by the
conditional value at risk instead: the mean of the lowest ``ceil(cvar_alpha * n_quantiles)``
quantiles, the expected return in the worst ``cvar_alpha`` share of outcomes (the
risk-sensitive action selection of distributional RL, e.g. Dabney et al. 2018b, "Implicit
Quantile Networks", with the CVaR distortion). Both the acting policy and the bootstrap
target's next action use that rank, so the learned distribution is that of the policy that
acts (the target stays the full quantile distribution of that action, as in QR-DQN).
``cvar_alpha=1`` is QR-DQN exactly.

Why for the dense intersection: crossing now has a two-valued outcome (arrive, or collide
with traffic that does not yield); a mean ranks a 7 % collision risk as a small loss, the
CVaR of the worst quarter sees it whole. It is a property of the learner, the same for every
arm of a comparison, not of the task.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import torch
from sb3_contrib import QRDQN
from sb3_contrib.common.utils import quantile_huber_loss
from sb3_contrib.qrdqn.policies import QRDQNPolicy, QuantileNetwork
from stable_baselines3.common.policies import BasePolicy

__all__ = ["CVaRQRDQN", "CVaRQRDQNPolicy", "cvar"]


def cvar(quantiles: torch.Tensor, alpha: float) -> torch.Tensor:
    """Return the CVaR of every action: the mean of its lowest ``ceil(alpha * n)`` quantiles.

    Args:
        quantiles: ``(batch, n_quantiles, actions)`` quantile estimates (any order: they are
            sorted here, as a network's estimates need not be monotone).
        alpha: The share of the worst outcomes, in ``(0, 1]``; 1 is the mean.

    Returns:
        ``(batch, actions)``.

    Examples:
        >>> q = torch.tensor([[[0.0, -4.0], [1.0, 2.0], [2.0, 5.0], [3.0, 5.0]]])
        >>> cvar(q, 1.0).tolist(), cvar(q, 0.25).tolist()
        ([[1.5, 2.0]], [[0.0, -4.0]])
    """
    n = quantiles.shape[1]
    k = max(1, math.ceil(alpha * n - 1e-9))
    if k >= n:
        return quantiles.mean(dim=1)
    return torch.sort(quantiles, dim=1).values[:, :k].mean(dim=1)


def _check_alpha(alpha: Any) -> float:
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)):
        raise ValueError(f"cvar_alpha must be a number in (0, 1], got {alpha!r}")
    if not 0.0 < float(alpha) <= 1.0:
        raise ValueError(f"cvar_alpha must be in (0, 1] (1: QR-DQN's mean), got {alpha!r}")
    return float(alpha)


class _CVaRQuantileNetwork(QuantileNetwork):
    """QR-DQN's quantile network, greedy on the CVaR of its quantiles."""

    def __init__(self, *args: Any, cvar_alpha: float = 1.0, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.cvar_alpha = _check_alpha(cvar_alpha)

    def _predict(self, observation: Any, deterministic: bool = True) -> torch.Tensor:
        return cvar(self(observation), self.cvar_alpha).argmax(dim=1).reshape(-1)


class CVaRQRDQNPolicy(QRDQNPolicy):
    """:class:`QRDQNPolicy` with ``cvar_alpha`` (a policy keyword, saved with the model)."""

    def __init__(self, *args: Any, cvar_alpha: float = 1.0, **kwargs: Any) -> None:
        self.cvar_alpha = _check_alpha(cvar_alpha)
        super().__init__(*args, **kwargs)

    def make_quantile_net(self) -> QuantileNetwork:
        """Return a quantile network greedy on the CVaR (a separate features extractor)."""
        net_args = self._update_features_extractor(self.net_args, features_extractor=None)
        return _CVaRQuantileNetwork(**net_args, cvar_alpha=self.cvar_alpha).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data["cvar_alpha"] = self.cvar_alpha
        return data


class CVaRQRDQN(QRDQN):
    """QR-DQN that acts and bootstraps on the CVaR of its quantiles (see the module).

    As :class:`sb3_contrib.QRDQN`; the share is the policy keyword ``cvar_alpha``
    (``policy_kwargs={"cvar_alpha": 0.25}``, in ``(0, 1]``, 1: QR-DQN), so a saved model and
    a run's ``hyperparams.yml`` keep it.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": CVaRQRDQNPolicy}

    @property
    def cvar_alpha(self) -> float:
        """The share of the worst outcomes the actions are ranked by."""
        return float(getattr(self.policy, "cvar_alpha", 1.0))

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """QR-DQN's quantile-regression update with the next action chosen by CVaR."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        losses = []
        for _ in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            discounts = data.discounts if data.discounts is not None else self.gamma
            with torch.no_grad():
                nxt = self.quantile_net_target(data.next_observations)
                best = cvar(nxt, self.cvar_alpha).argmax(dim=1)
                index = best[:, None, None].expand(batch_size, self.n_quantiles, 1)
                nxt = nxt.gather(dim=2, index=index).squeeze(dim=2)
                target = data.rewards + (1 - data.dones) * discounts * nxt
            actions = data.actions[..., None].long().expand(batch_size, self.n_quantiles, 1)
            current = self.quantile_net(data.observations).gather(dim=2, index=actions)
            loss = quantile_huber_loss(current.squeeze(dim=2), target, sum_over_quantiles=True)
            losses.append(loss.item())
            self.policy.optimizer.zero_grad()
            loss.backward()  # type: ignore[no-untyped-call]
            if self.max_grad_norm is not None:
                torch.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", float(np.mean(losses)))
