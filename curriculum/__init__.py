"""The paper's task metric, the curriculum manager that orders tasks with it, and the curriculum runner."""

from .manager import CurriculumManager, Plan, Stage
from .metric import complexity, similarity, similarity_matrix

__all__ = ["CurriculumManager", "Plan", "Stage", "complexity", "similarity", "similarity_matrix"]
