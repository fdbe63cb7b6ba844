"""Fixtures shared by guide_policy's tests."""

import pytest


@pytest.fixture
def baseline_with_stop_bias():
    """Return make(bias, lead=3): a BaselineGuide whose stop logit is always `bias`."""
    import torch

    from guide_policy.baseline import Baseline, BaselineConfig, BaselineGuide

    def make(bias, lead=3):
        torch.manual_seed(1)
        model = Baseline(BaselineConfig(lead_steps=lead))
        with torch.no_grad():
            model.head.weight[2].zero_()
            model.head.bias[2] = bias
        return BaselineGuide(model)
    return make
