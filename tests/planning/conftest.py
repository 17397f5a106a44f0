import pytest

from gcs.mission import load_mission
from gcs.planning import Planner, plan_mission

PAPER = "missions/paper.yaml"


@pytest.fixture(scope="session")
def paper_mission():
    return load_mission(PAPER)


@pytest.fixture(scope="session")
def paper_result(paper_mission):
    return plan_mission(paper_mission, Planner())
