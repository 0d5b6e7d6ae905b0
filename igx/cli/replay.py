"""`igx replay ID`: episodes of a run's trained policy as an animated GIF, the expert's choice
written under every frame.

Needs torch and the trainer (to rebuild the network the checkpoint belongs to), so everything
heavy is imported inside the command. Minigrid frames are gymnasium's `rgb_array` renderings;
the graph examples render only text (`ansi`), which is drawn into an image here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from igx.cli import output
from igx.cli.choices import complete_run_id
from igx.errors import ConfigError, IgxError

BANNER_HEIGHT = 46
TEXT_FRAME_SIZE = (420, 52)  # graph examples: the ansi line drawn on a blank canvas
MATCH, MISMATCH, PLAIN = (0, 140, 0), (190, 0, 0), (20, 20, 20)


REPLAYABLE_FAMILIES = ("minigrid", "graph")  # stateless policies; a recurrent one needs its memory fed


def check_replayable(run) -> None:
    import environments

    try:
        family = environments.get_env_info(run.env).family
    except environments.UnknownEnvironment:
        raise IgxError(f"run {run.id} is on {run.env!r}, which this build does not know") from None
    if family not in REPLAYABLE_FAMILIES:
        raise IgxError(f"igx replay draws Minigrid and graph-example runs; {run.env} ({family}) is not supported yet")


def load_policy(run):
    """The evaluated network of `run` at its recorded checkpoint; IgxError where there is none."""
    if not run.checkpoint:
        raise IgxError(f"run {run.id} ({run.name}) has no checkpoint yet (status {run.status}); "
                       f"train it first (`igx resume {run.id}`) or wait for its first checkpoint")
    from igx.agents.trainer import Trainer
    from igx.runs.checkpoints import read_checkpoint

    state = read_checkpoint(Path(run.checkpoint), run.checkpoint_sha256)
    trainer = Trainer(run.config, run.seed)
    trainer.load_state_dict(state)
    return trainer.deployed.eval()


def action_label(env, family: str, obs: dict, action: int) -> str:
    if family == "minigrid":
        from environments.minigrid.render import ACTION_NAMES

        return ACTION_NAMES[action]
    example = env.unwrapped.example  # graph: action i takes the i-th successor of the node
    successors = example.successors[int(obs["node"])]
    return f"to {example.node_names[successors[action]]}" if action < len(successors) else "stay"


def banner_font():
    """Pillow's built-in font at a readable size (older Pillow: its fixed bitmap font)."""
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=12)
    except TypeError:
        return ImageFont.load_default()


def frame_image(env, family: str):
    """The current state as an RGB PIL image."""
    from PIL import Image, ImageDraw

    if family == "minigrid":
        return Image.fromarray(env.render())
    canvas = Image.new("RGB", TEXT_FRAME_SIZE, "white")
    text = env.render().rstrip().replace(", ", "\n", 1)
    ImageDraw.Draw(canvas).multiline_text((10, 8), text, fill=PLAIN, font=banner_font())
    return canvas


def with_banner(image, lines: list[tuple[str, tuple[int, int, int]]]):
    """`image` with a strip of text lines (each with its colour) underneath."""
    from PIL import Image, ImageDraw

    framed = Image.new("RGB", (max(image.width, 320), image.height + BANNER_HEIGHT), "white")
    framed.paste(image, (0, 0))
    draw, font = ImageDraw.Draw(framed), banner_font()
    for row, (text, colour) in enumerate(lines):
        draw.text((6, image.height + 4 + 18 * row), text, fill=colour, font=font)
    return framed


def record_episode(env, family: str, network, generator, seed: int, episode: int, total: int) -> list:
    """Frames of one episode: the state, the agent's sampled action and the expert's action."""
    import numpy as np
    import torch

    from igx.agents.sampling import sample_actions

    obs, _ = env.reset(seed=seed)
    frames, episode_return, step, done = [], 0.0, 0, False
    while not done:
        batch = {key: torch.as_tensor(np.asarray(value)[None]) for key, value in obs.items()}
        with torch.no_grad():
            logits, _ = network(batch)
        action = int(sample_actions(logits, generator)[0])
        expert = int(obs["expert"])
        agent_text = f"agent: {action_label(env, family, obs, action)}"
        expert_text = f"expert: {action_label(env, family, obs, expert)}"
        colour = MATCH if action == expert else MISMATCH
        header = f"episode {episode + 1}/{total}  step {step}  return {episode_return:.2f}"
        frames.append(with_banner(frame_image(env, family), [(header, PLAIN), (f"{agent_text}   {expert_text}", colour)]))
        obs, reward, terminated, truncated, info = env.step(action)
        episode_return += float(reward)
        step += 1
        done = terminated or truncated
    outcome = "success" if info.get("success") else ("time limit" if truncated else "failure")
    frames.append(with_banner(frame_image(env, family), [
        (f"episode {episode + 1}/{total}  ended after {step} steps: {outcome}", PLAIN),
        (f"return {episode_return:.2f}", PLAIN)]))
    return frames


def write_gif(frames: list, path: Path, fps: int) -> None:
    from PIL import Image

    from igx.runs.paths import ensure_dir

    ensure_dir(path.parent, what="replay directory")
    size = (max(f.width for f in frames), max(f.height for f in frames))
    padded = []
    for frame in frames:  # a GIF has one canvas size
        canvas = Image.new("RGB", size, "white")
        canvas.paste(frame, (0, 0))
        padded.append(canvas)
    padded[0].save(path, save_all=True, append_images=padded[1:], duration=max(1, 1000 // fps), loop=0)


def replay_command(
    run_id: str = typer.Argument(..., autocompletion=complete_run_id, help="Run id or unique prefix (see `igx ls`)."),
    episodes: int = typer.Option(3, "--episodes", help="Episodes to record."),
    out: Optional[Path] = typer.Option(None, "--out", help="GIF file to write (default $IGX_HOME/figures/<run id>.gif)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the episodes' starts and of the sampled actions."),
    fps: int = typer.Option(4, "--fps", help="Frames per second of the GIF."),
) -> None:
    """Render episodes of a run's trained policy (sampled actions) as an animated GIF, with the
    expert's choice at every step (green: the agent agrees, red: it does not)."""
    if episodes < 1:
        raise ConfigError(f"--episodes must be at least 1, got {episodes}")
    if fps < 1:
        raise ConfigError(f"--fps must be at least 1, got {fps}")
    from igx.cli.listing import open_registry_for_reading
    from igx.runs import paths

    run = open_registry_for_reading().get(run_id)
    check_replayable(run)
    network = load_policy(run)
    frames = record_run(run, network, episodes, seed)
    target = out or paths.igx_home() / "figures" / f"{run.id}.gif"
    write_gif(frames, target, fps)
    output.stdout.print(str(target), highlight=False, markup=False, soft_wrap=True)


def record_run(run, network, episodes: int, seed: int) -> list:
    import gymnasium
    import numpy as np
    import torch

    import environments  # registers the gymnasium ids

    info = environments.get_env_info(run.env)
    mode = "rgb_array" if info.family == "minigrid" else "ansi"
    env = gymnasium.make(info.gym_id, render_mode=mode)
    generator = torch.Generator().manual_seed(seed)
    starts = np.random.SeedSequence(seed).generate_state(episodes)
    frames = []
    try:
        for episode in range(episodes):
            frames += record_episode(env, info.family, network, generator, int(starts[episode]), episode, episodes)
    finally:
        env.close()
    return frames
