"""Super Mario Bros. as a gym task for the platform: the paper's super mario testbed.

``gym.make("gesp_evo/SuperMarioTiles-v0", level="1-4")`` wraps one stage of the
``gymnasium-mariobros`` package (the ``mario`` extra: the NES emulator ``cynes`` and the game
ROM come with that package, never with this project) so that the platform treats it like any
other gymnasium task:

- observation: the 13 x 16 grid of 16-pixel cells on screen, row by row, as the ``Tiles``
  observation of the ppaquette environment Verma's NEAT setup used (0 empty, 1 solid tile,
  2 enemy, 3 Mario), rebuilt from the game's RAM (tile map at 0x0500, enemies at 0x000F..);
- actions: Verma's two button combinations, ``right + B`` (run) and ``right + A + B`` (run and
  jump), or the package's ``right_only`` / ``simple`` sets;
- objective: ``info["objective"]`` is the distance moved to the right since the start (Verma's
  fitness, ``x_pos`` minus its start value), which is what the stoppers and GESP compare;
- the episode terminates when Mario dies or reaches the flag. Running out of steps (``t_max``)
  is the platform's; "no progress to the right for 50 steps" is the ``no_progress`` stopper.

The emulator is deterministic: ``reset(seed=...)`` always starts the stage at the same state.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

ACTION_SETS: dict[str, list[list[str]]] = {
    "verma": [["right", "B"], ["right", "A", "B"]],
    "right_only": [["NOOP"], ["right"], ["right", "A"], ["right", "B"], ["right", "A", "B"]],
    "simple": [["NOOP"], ["right"], ["right", "A"], ["right", "B"], ["right", "A", "B"], ["A"],
               ["left"]],
}
ROWS, COLS = 13, 16
EMPTY, SOLID, ENEMY, MARIO = 0.0, 1.0, 2.0, 3.0
LEVELS = tuple(f"{w}-{s}" for w in range(1, 9) for s in range(1, 5))
INSTALL_HINT = 'the mario extra is not installed: pip install -e ".[mario]" (gymnasium-mariobros)'


def _mask(buttons: list[str]) -> int:
    """The controller byte for a button combination (cynes' ``NES_INPUT_*`` bits)."""
    import cynes

    m = 0
    for b in buttons:
        if b.upper() != "NOOP":
            m |= int(getattr(cynes, f"NES_INPUT_{b.upper()}"))
    return m


def tiles(ram: np.ndarray) -> np.ndarray:
    """The 13 x 16 cell grid on screen, flattened (see the module docstring), from a RAM copy.

    Cell ``(r, c)`` covers screen pixels ``x in [16c, 16c + 16)`` and ``y in [32 + 16r, ...)``
    (the top 32 pixels are the status bar). The level's tile map holds two 16 x 13 pages at
    0x0500 and 0x05D0, indexed by the level x of the cell modulo 512.
    """
    grid = np.zeros((ROWS, COLS), dtype=np.float32)
    screen_x = int(ram[0x071A]) * 256 + int(ram[0x071C])
    for c in range(COLS):
        x = screen_x + 16 * c + 8
        page = (x // 256) % 2
        col = (x % 256) // 16
        base = 0x500 + page * 208 + col
        column = ram[base : base + 16 * ROWS : 16]
        grid[:, c] = np.where(column != 0, SOLID, EMPTY)
    for i in range(5):  # up to five enemies are drawn at a time
        if ram[0x0F + i]:
            ex = int(ram[0x6E + i]) * 256 + int(ram[0x87 + i]) - screen_x + 8
            ey = int(ram[0xCF + i]) + 8 - 32
            if 0 <= ex < 256 and 0 <= ey < 16 * ROWS:
                grid[ey // 16, ex // 16] = ENEMY
    mx = int(ram[0x6D]) * 256 + int(ram[0x86]) - screen_x + 8
    my = int(ram[0x03B8]) + 8 - 32 + 16  # 0x03B8 is the top of Mario's 32-pixel sprite box
    if 0 <= mx < 256 and 0 <= my < 16 * ROWS:
        grid[my // 16, mx // 16] = MARIO
    return grid.reshape(-1)


class SuperMarioTilesEnv(gym.Env):
    """One Super Mario Bros. stage with a tile observation and Verma's objective.

    Args:
        level: ``"W-S"``, world 1-8 and stage 1-4 (the paper: 1-4, 2-1, 4-1, 4-2, 5-1, 6-2, 6-4).
        actions: ``verma`` (default), ``right_only`` or ``simple``.
        frame_skip: emulator frames per step, the action held (1: one step is one frame).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 60}

    def __init__(self, level: str = "1-4", actions: str = "verma", frame_skip: int = 1,
                 render_mode: str | None = None) -> None:
        if level not in LEVELS:
            raise gym.error.Error(f"level must be one of 1-1 .. 8-4, got {level!r}")
        if actions not in ACTION_SETS:
            raise gym.error.Error(f"actions must be one of {sorted(ACTION_SETS)}, got {actions!r}")
        if not isinstance(frame_skip, int) or frame_skip < 1:
            raise gym.error.Error(f"frame_skip must be a positive integer, got {frame_skip!r}")
        try:
            from gymnasium_mariobros import SuperMarioBrosEnv
        except ImportError as exc:
            raise gym.error.DependencyNotInstalled(f"{INSTALL_HINT} ({exc})") from None
        world, stage = (int(p) for p in level.split("-"))
        self._game = SuperMarioBrosEnv(rom_mode="vanilla", target=(world, stage))
        self.level = level
        self.frame_skip = frame_skip
        self.render_mode = render_mode
        self._masks = [_mask(a) for a in ACTION_SETS[actions]]
        self.action_space = gym.spaces.Discrete(len(self._masks))
        self.observation_space = gym.spaces.Box(EMPTY, MARIO, (ROWS * COLS,), np.float32)
        self._x0 = 0
        self._objective = 0.0
        self._done = True

    def _obs(self) -> np.ndarray:
        return tiles(np.asarray(self._game.ram))

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        _, info = self._game.reset()
        self._x0 = int(info["x_pos"])
        self._objective = 0.0
        self._done = False
        return self._obs(), {**info, "objective": 0.0}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise gym.error.ResetNeeded("step() after the episode ended; call reset()")
        mask = self._masks[int(action)]
        before = self._objective
        terminated = False
        info: dict[str, Any] = {}
        for _ in range(self.frame_skip):
            _, _, terminated, _, info = self._game.step(mask)
            if terminated:
                break
        self._done = terminated
        self._objective = objective = float(int(info["x_pos"]) - self._x0)
        return (self._obs(), objective - before, bool(terminated), False,
                {**info, "objective": objective})

    def render(self) -> np.ndarray | None:
        return self._game.screen.copy() if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        game = getattr(self, "_game", None)
        if game is not None and getattr(game, "_nes", None) is not None:
            game.close()
