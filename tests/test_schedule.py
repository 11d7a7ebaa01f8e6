"""The final pass's step size: train.final_lr_fraction."""

import pytest

from panomap.config import TrainConfig
from panomap.scene.schedule import final_pass_lr


@pytest.mark.parametrize("fraction, done, share", [
    (1.0, 0.7, 1.0), (0.1, 0.0, 1.0), (0.1, 0.5, 0.55), (0.1, 1.0, 0.1), (0.3, 1.0, 0.3)])
def test_cosine_from_full_step_to_the_fraction(fraction, done, share):
    cfg = TrainConfig(final_lr_fraction=fraction)
    assert final_pass_lr(cfg, done) == pytest.approx(share * cfg.learning_rate)


def test_it_only_falls():
    cfg = TrainConfig(final_lr_fraction=0.1)
    lrs = [final_pass_lr(cfg, i / 20) for i in range(21)]
    assert all(a > b for a, b in zip(lrs, lrs[1:], strict=False))
