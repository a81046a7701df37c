"""Followers on a cycle, solved together: each reads its neighbours' r_j and r_j' of the same
tick, as Theorem 1 has them (xi_j'' = r_j now), not of the tick before.

The law (23), averaged over N_i, is affine in the neighbours' feed-forward: with every
follower's own terms b_i (its edges' -K_D e' - K_P e + C'' and what it reads from the
leader), r_f = b + W r_f, where W (F x F, followers in the fleet's row order) has 1 / card
N_i at (i, j) for every follower j in N_i. W's rows sum to at most 1 and the leader reaches
every follower, so I - W is invertible (it is the followers' block of Delta^-1 L(G) + E_n,
the P of (37)) and r_f = (I - W)^-1 b, once per tick for the whole fleet. r_i' = -K_D
(xi_i'' - feed_i) + rest_i is affine in the same way, with feed_i and rest_i carrying the
neighbours' r_j and r_j' through W.
"""

from __future__ import annotations

import numpy as np


class CycleSolve:
    """(I - W)^-1 for one graph, and the tick's r_f and r_f' from their own terms."""

    def __init__(self, owner: np.ndarray, neighbour: np.ndarray, count: np.ndarray,
                 first_row: int, followers: int) -> None:
        """Edges (E,) as `gcs.control.fleet` lays them out: owner (the follower's index
        among the followers), neighbour (the fleet row read; rows below first_row are the
        leader's), count (card N_i of the owner); `followers` rows from first_row on."""
        w = np.zeros((followers, followers))
        for i, j, n in zip(owner, neighbour, count, strict=True):
            if j >= first_row:
                w[int(i), int(j) - first_row] += 1.0 / float(n)
        self.w = w
        """W, 1: follower i's weight on follower j's r_j."""
        self.inverse = np.linalg.inv(np.eye(followers) - w)
        """(I - W)^-1."""
        self.joint = neighbour >= first_row
        """(E,) the edges whose neighbour is solved with its reader."""

    def accelerations(self, own_terms: np.ndarray) -> np.ndarray:
        """r_f (F, 3), m/s^2, from b (F, 3): each follower's r_i with every follower
        neighbour's r_j taken as zero."""
        return self.inverse @ own_terms

    def jerks(self, own_terms: np.ndarray, r_own: np.ndarray, r: np.ndarray,
              unknown: np.ndarray, kd: np.ndarray) -> np.ndarray:
        """r_f' (F, 3), m/s^3. own_terms: each follower's r_i' with every follower
        neighbour's r_j and r_j' taken as zero and xi_i'' = r_own where it is not measured
        (unknown, (F, 3) bool); r: the solved r_f; kd (F, 3) the followers' K_D. The solved
        r_i' has xi_i'' = r_i where unknown and feed_i gains (W r)_i, rest_i (W r')_i."""
        corrected = own_terms - kd * np.where(unknown, r - r_own, 0.0) + kd * (self.w @ r)
        return self.inverse @ corrected
