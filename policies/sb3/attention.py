"""An ego-attention features extractor for stable-baselines3 (``train.py --extractor attention``).

The idea of Leurent & Mercat (2019), "Social Attention for Autonomous Decision-Making in Dense
Traffic" (rl-agents' ``EgoAttentionNetwork``, highway-env's intersection baseline): every row
of the observation (one agent: the ego first, then the others) is embedded by one shared
MLP; the ego's embedding is the query of a multi-head attention over the embeddings of all
rows (the ego's included) as keys and values; the features are the ego's embedding and the
attention's output side by side. The policy's own ``net_arch`` (SB3's Q-network or
actor/critic heads) sits on top.

Absent rows are masked, not zeros: a row whose presence column is 0 (an empty row of the
dense env, or one that :class:`rs_gym.wrappers.RiskShadowingObservation` blanked) is left out
of the attention (``key_padding_mask``) and its content is zeroed before the embedding, so the
features do not depend on what a masked row holds, and a policy cannot tell a blanked agent
from no agent. The ego's row (row 0) is always attended to (the softmax has at least one
term).

The observation must be 2-D, ``(rows, features)``: build the env with
``observation_flatten=False`` (``train.py --extractor attention`` does; SB3 saves the class
by reference, so a saved model reloads wherever :mod:`policies.sb3.attention` imports).
"""

from __future__ import annotations

from itertools import pairwise

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

__all__ = ["EgoAttentionExtractor"]


class EgoAttentionExtractor(BaseFeaturesExtractor):
    """Ego-attention over the rows of a ``(rows, features)`` observation, absent rows masked.

    Features: ``[ego embedding, attention output]``, ``2 * embed_dim`` values.

    Args:
        observation_space: A ``Box`` of shape ``(rows, features)`` (the ego's row first).
        embed_dim: Width of the row embedding and of the attention (divisible by ``heads``).
        heads: Attention heads.
        layers: Hidden layers of the row encoder (ReLU), before its last linear layer to
            ``embed_dim``.
        presence_index: The column that holds presence (1 present, 0 absent or blanked).

    Raises:
        ValueError: If the space is not a 2-D ``Box`` (the message says how to get one),
            ``embed_dim`` is not a positive multiple of ``heads``, or ``presence_index`` is
            not a column.

    Examples:
        >>> import numpy as np
        >>> space = gym.spaces.Box(-1.0, 1.0, (4, 7), np.float32)
        >>> extractor = EgoAttentionExtractor(space, embed_dim=16, heads=2)
        >>> extractor(torch.zeros(3, 4, 7)).shape
        torch.Size([3, 32])
    """

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        embed_dim: int = 64,
        heads: int = 2,
        layers: tuple[int, ...] | list[int] = (64,),
        presence_index: int = 0,
    ) -> None:
        shape = getattr(observation_space, "shape", None)
        if not isinstance(observation_space, gym.spaces.Box) or shape is None or len(shape) != 2:
            raise ValueError(
                "EgoAttentionExtractor needs a (rows, features) Box observation, got"
                f" {observation_space}; build the env with observation_flatten=False"
                " (train.py --extractor attention does)"
            )
        if not (isinstance(heads, int) and heads >= 1):
            raise ValueError(f"heads must be an integer >= 1, got {heads!r}")
        if not (isinstance(embed_dim, int) and embed_dim >= 1 and embed_dim % heads == 0):
            raise ValueError(
                f"embed_dim must be a positive multiple of heads ({heads}), got {embed_dim!r}"
            )
        rows, columns = int(shape[0]), int(shape[1])
        if not (isinstance(presence_index, int) and 0 <= presence_index < columns):
            raise ValueError(
                f"presence_index must be a column in [0, {columns}), got {presence_index!r}"
            )
        super().__init__(observation_space, features_dim=2 * embed_dim)
        self.rows, self.columns = rows, columns
        self.presence_index = presence_index
        sizes = [columns, *(int(n) for n in layers)]
        encoder: list[nn.Module] = []
        for n_in, n_out in pairwise(sizes):
            encoder += [nn.Linear(n_in, n_out), nn.ReLU()]
        encoder += [nn.Linear(sizes[-1], embed_dim), nn.ReLU()]
        self.encoder = nn.Sequential(*encoder)
        self.attention = nn.MultiheadAttention(embed_dim, heads, batch_first=True)

    def masks(self, observations: torch.Tensor) -> torch.Tensor:
        """Return the ``(batch, rows)`` mask of the rows left out: presence 0, never the ego's."""
        absent = observations[..., self.presence_index] == 0
        absent[:, 0] = False
        return absent

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """Return the features of a batch of observations, ``(batch, 2 * embed_dim)``."""
        absent = self.masks(observations)
        rows = observations * (~absent).unsqueeze(-1).to(observations.dtype)
        embedded = self.encoder(rows)  # (batch, rows, embed)
        ego = embedded[:, :1]
        attended, _ = self.attention(
            ego, embedded, embedded, key_padding_mask=absent, need_weights=False
        )
        return torch.cat([ego[:, 0], attended[:, 0]], dim=-1)

    def attention_weights(self, observations: torch.Tensor) -> torch.Tensor:
        """Return the ego's attention over the rows, ``(batch, heads, rows)`` (for plots).

        A masked row's weight is exactly 0.
        """
        absent = self.masks(observations)
        rows = observations * (~absent).unsqueeze(-1).to(observations.dtype)
        embedded = self.encoder(rows)
        _, weights = self.attention(
            embedded[:, :1],
            embedded,
            embedded,
            key_padding_mask=absent,
            need_weights=True,
            average_attn_weights=False,
        )
        return weights[:, :, 0]
