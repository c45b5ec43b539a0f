"""recipes/close_goals.py: close-by goals from short random rollouts, usable as a targets file."""

import torch

from tests.recipes.recipe_files import load


def test_close_goals_file(tmp_path, capsys):
    out = load("close_goals").main(["env=dcg/CrossGrid-v0", "steps=20", "n=6", f"out={tmp_path / 'goals.pt'}"])
    goals = torch.load(out)
    assert set(goals) == {"train", "validation"} and torch.equal(goals["train"], goals["validation"])
    assert goals["train"].shape == (6, 2)
    # 20 steps of at most 0.01 (CrossGrid's max speed) from the origin
    assert (goals["train"].norm(dim=-1) <= 20 * 0.01 * 2**0.5 + 1e-6).all()
    assert len(torch.unique(goals["train"], dim=0)) == 6
    assert "6 goals after 20 random steps" in capsys.readouterr().out
