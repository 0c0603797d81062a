"""The interface a guidance mode implements: what it plans at resolution, which targets the run's
legs take. Both backends ask only this interface, never the mode's name."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from mm_mujoco.scenario import GuidanceSettings, Scenario


class GuidanceMode(ABC):
    """A way of handing the LbCS controller its targets (``guidance.mode``)."""

    name: str

    def check(self, scenario: Scenario) -> None:  # noqa: B027 — optional: most modes plan nothing
        """Refuse (ConfigError) a scenario whose plan or run would pass the work bounds, before
        anything is planned; the default has nothing to check."""

    @abstractmethod
    def plan(self, scenario: Scenario) -> GuidanceSettings:
        """The scenario's guidance settings completed for a run (e.g. with planned waypoints)."""

    @abstractmethod
    def leg_targets(self, scenario: Scenario) -> np.ndarray:
        """(K, 2) targets of the run's legs in order; the last one is ``scenario.target_center``."""
