"""BabyAI-Text's description of the egocentric view: a hand-checked seed and made-up views."""

from __future__ import annotations

import numpy as np
from minigrid.core.constants import COLOR_TO_IDX, OBJECT_TO_IDX, STATE_TO_IDX

from mctsep.envs.babyai.describe import NOTHING, describe
from mctsep.envs.babyai.engine import BabyAIEnv
from tests.envs.babyai.helpers import eval_tasks


def view(cells: dict[tuple[int, int], tuple[str, str, str]], fill: str = "empty") -> np.ndarray:
    """A 7 x 7 egocentric encoding ([x][y], the agent at (3, 6)) with the given cells."""
    image = np.zeros((7, 7, 3), dtype=np.uint8)
    image[:, :, 0] = OBJECT_TO_IDX[fill]
    for (x, y), (kind, colour, state) in cells.items():
        image[x, y] = (OBJECT_TO_IDX[kind], COLOR_TO_IDX[colour], STATE_TO_IDX[state])
    return image


def test_the_first_test_task_reads_as_checked_by_hand() -> None:
    # BabyAI-GoToRedBallGrey-v0, seed 2000000000; the room (pprint_grid, ^^ the agent, facing
    # up; AR red ball, AG/KG/BG grey ball/key/box):
    #   WGWGWGWGWGWGWGWG
    #   WG    ARKG    WG
    #   WGAG  BGBG    WG
    #   WG        KG  WG
    #   WGKG          WG
    #   WG  ^^        WG
    #   WG      BG    WG      (behind the agent: not in view)
    #   WGWGWGWGWGWGWGWG
    # The agent is at x=2, y=5; its view reaches 3 cells to each side, so the right wall
    # (5 steps away) is out of view and not named.
    env = BabyAIEnv()
    first = env.reset(eval_tasks()[0])
    assert env.minigrid.pprint_grid().splitlines()[5] == "WG  ^^        WG"
    assert first == (
        "Your task is to: go to the red ball\n\n"
        "You see a wall 5 steps forward\n"
        "You see a wall 2 steps left\n"
        "You see a grey ball 1 step left and 3 steps forward\n"
        "You see a grey key 1 step left and 1 step forward\n"
        "You see a red ball 1 step right and 4 steps forward\n"
        "You see a grey box 1 step right and 3 steps forward\n"
        "You see a grey key 2 steps right and 4 steps forward\n"
        "You see a grey box 2 steps right and 3 steps forward\n"
        "You see a grey key 3 steps right and 2 steps forward"
    )
    # Facing east: ahead is +x (the east wall at x=7), left is north. The red ball (x=3, y=1)
    # is now 4 cells to the left, outside the 7-wide view; the grey box behind the agent
    # (x=4, y=6) comes into view on the right.
    assert env.step("turn right").observation == (
        "You see a wall 5 steps forward\n"
        "You see a wall 2 steps right\n"
        "You see a grey box 3 steps left and 2 steps forward\n"
        "You see a grey box 3 steps left and 1 step forward\n"
        "You see a grey key 2 steps left and 3 steps forward\n"
        "You see a grey box 1 step right and 2 steps forward"
    )


def test_carried_objects_walls_and_doors() -> None:
    image = view({
        (3, 6): ("ball", "red", "open"),            # carried: drawn on the agent's cell
        (3, 2): ("wall", "grey", "open"),           # ahead, 4 steps
        (0, 6): ("wall", "grey", "open"),           # left, 3 steps
        (5, 6): ("door", "blue", "open"),           # right, 2 steps: a door, not a wall
        (6, 6): ("wall", "grey", "open"),           # behind that door: not the nearest
        (2, 5): ("door", "yellow", "locked"),
        (4, 0): ("box", "green", "open"),
    })
    assert describe(image) == [
        "You carry a red ball",
        "You see a wall 4 steps forward",
        "You see a wall 3 steps left",
        "You see a locked yellow door 1 step left and 1 step forward",
        "You see a green box 1 step right and 6 steps forward",
        "You see an open blue door 2 steps right",
    ]


def test_unseen_cells_do_not_stop_the_wall_scan_and_an_empty_view_says_so() -> None:
    ahead = view({(3, 0): ("wall", "grey", "open")}, fill="unseen")
    assert describe(ahead) == ["You see a wall 6 steps forward"]
    assert describe(view({})) == [NOTHING]
    closed = view({(3, 5): ("door", "purple", "closed")})
    assert describe(closed) == ["You see a closed purple door 1 step forward"]
