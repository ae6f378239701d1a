"""The classifiers' torch modules: batched runs train exactly as separate ones, the im2col convolution
is a convolution, the class-weighted loss is torch's, ModDrop never drops both modalities."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from caver_cli.tasks.classify_models import (
    SETTINGS,
    AudioEncoder,
    MaterialNet,
    RunConv1d,
    balanced_class_weights,
    fit,
    frame_windows,
    fuse,
    modality_masks,
    probabilities,
    weighted_loss,
)

FAST = replace(SETTINGS, epochs=25, fusion_epochs=10)


def _data(runs: int, n: int = 24, seed: int = 0):
    gen = torch.Generator().manual_seed(seed)
    vision = torch.randn(runs, n, 7, generator=gen)
    audio = torch.randn(runs, n, 96, 19, generator=gen)
    targets = torch.randint(0, 6, (runs, n), generator=gen)
    return vision, audio, targets


def test_a_run_trained_in_a_batch_equals_the_run_trained_alone():
    vision, audio, targets = _data(3)
    seeds = [11, 22, 33]
    batch = fit(vision, audio, targets, n_classes=6, seeds=seeds, s=FAST)
    alone = fit(vision[1:2], audio[1:2], targets[1:2], n_classes=6, seeds=seeds[1:2], s=FAST)
    assert set(batch) == {"audiovisual", "audio", "vision"}
    for kind in batch:
        p_batch = probabilities(batch[kind], vision, audio)
        p_alone = probabilities(alone[kind], vision[1:2], audio[1:2])[0]
        torch.testing.assert_close(p_batch[1], p_alone, atol=1e-5, rtol=1e-4)
        assert not torch.allclose(p_batch[0], p_batch[1])  # and the runs really are different networks


def test_same_seed_same_networks_bit_for_bit():
    vision, audio, targets = _data(2)
    a = fit(vision, audio, targets, n_classes=6, seeds=[5, 6], s=FAST)
    b = fit(vision, audio, targets, n_classes=6, seeds=[5, 6], s=FAST)
    for kind in a:
        assert all(torch.equal(x, y) for x, y in zip(a[kind].state_dict().values(), b[kind].state_dict().values()))
    c = fit(vision, audio, targets, n_classes=6, seeds=[5, 7], s=FAST)
    assert torch.equal(a["vision"].head.weight[0], c["vision"].head.weight[0])
    assert not torch.equal(a["vision"].head.weight[1], c["vision"].head.weight[1])


def test_the_audiovisual_network_starts_as_the_mean_of_the_unimodal_ones():
    vision, audio, targets = _data(2)
    nets = fit(vision, audio, targets, n_classes=6, seeds=[1, 2], s=FAST)
    joint = fuse(nets["vision"], nets["audio"], n_classes=6, s=FAST, seeds=[9, 9])
    windows = AudioEncoder.windows(audio)
    with torch.no_grad():
        expected = 0.5 * (nets["vision"](vision, None) + nets["audio"](None, windows))
        torch.testing.assert_close(joint(vision, windows), expected, atol=1e-5, rtol=1e-5)
    # fine-tuning then moved it (the fitted one differs from its starting point)
    with torch.no_grad():
        assert not torch.allclose(nets["audiovisual"](vision, windows), expected, atol=1e-3)


def test_training_restores_the_callers_torch_settings():
    threads = torch.get_num_threads()
    mode = torch.get_deterministic_debug_mode()
    vision, audio, targets = _data(1)
    fit(vision, audio, targets, n_classes=6, seeds=[0], s=FAST)
    assert torch.get_num_threads() == threads and torch.get_deterministic_debug_mode() == mode


@pytest.mark.parametrize("stride", [1, 2])
def test_im2col_convolution_equals_torch_conv1d(stride):
    gen = torch.Generator().manual_seed(1)
    conv = RunConv1d(5, 4, 3, [torch.Generator().manual_seed(s) for s in (1, 2)])
    x = torch.randn(2, 3, 5, 19, generator=gen)  # (R, N, C, T)
    y = conv(frame_windows(x.transpose(2, 3), 3, stride))  # (R, N, T', C_out)
    for r in range(2):
        # weight row j * C_in + c is input channel c at offset j - 1
        w = conv.linear.weight[r].reshape(3, 5, 4).permute(2, 1, 0)  # (C_out, C_in, kernel)
        ref = torch.nn.functional.conv1d(x[r], w, conv.linear.bias[r, 0], stride=stride, padding=1)
        torch.testing.assert_close(y[r].transpose(1, 2), ref, atol=1e-5, rtol=1e-5)
    assert AudioEncoder.windows(x.reshape(2, 3, 5, 19)).shape == (2, 3, 10, 15)


def test_the_audio_encoder_needs_a_frame_for_each_third_of_the_clip():
    encoder = AudioEncoder(96, SETTINGS, [torch.Generator().manual_seed(0)])
    gen = torch.Generator().manual_seed(2)
    shortest = torch.randn(1, 2, 96, AudioEncoder.min_frames(), generator=gen)
    latent = encoder(AudioEncoder.windows(shortest))
    assert latent.shape == (1, 2, SETTINGS.audio_latent) and torch.isfinite(latent).all()
    # one frame fewer would leave a third without a frame after the stride (its average NaN)
    with pytest.raises(ValueError, match="at least 5 frames, got 4"):
        AudioEncoder.windows(shortest[..., :-1])


def test_weighted_loss_is_torch_cross_entropy_with_class_weights_per_run():
    gen = torch.Generator().manual_seed(3)
    logits = torch.randn(2, 10, 6, generator=gen)
    targets = torch.tensor([[0, 0, 0, 0, 0, 0, 1, 1, 2, 2], [5, 5, 4, 4, 4, 4, 4, 4, 4, 4]])
    weights = balanced_class_weights(targets, 6)
    # every class present weighs its samples so that the classes count equally; absent classes weigh 0
    np.testing.assert_allclose(weights[0].numpy(), [10 / 18, 10 / 6, 10 / 6, 0, 0, 0], rtol=1e-6)
    np.testing.assert_allclose((weights[1] * torch.bincount(targets[1], minlength=6)).numpy(), [0, 0, 0, 0, 5, 5])
    expected = sum(torch.nn.functional.cross_entropy(logits[r], targets[r], weight=weights[r]) for r in range(2))
    torch.testing.assert_close(weighted_loss(logits, targets, weights), expected)


def test_moddrop_drops_each_modality_with_probability_p_and_never_both():
    gens = [torch.Generator().manual_seed(s) for s in range(4)]
    keep_vision, keep_audio = modality_masks(gens, 20_000, 0.25)
    assert keep_vision.shape == (4, 20_000, 1)
    assert torch.all(keep_vision + keep_audio >= 1)
    assert abs(1 - keep_vision.mean().item() - 0.25) < 0.01 and abs(1 - keep_audio.mean().item() - 0.25) < 0.01


def test_unknown_kind_is_refused():
    with pytest.raises(ValueError, match="kind"):
        MaterialNet("smell", vision_dim=3, audio_channels=96, n_classes=6, s=SETTINGS, seeds=[0])


def test_a_zero_vision_weight_leaves_the_audiovisual_answer_to_audio():
    vision, audio, targets = _data(2)
    nets = fit(vision, audio, targets, n_classes=6, seeds=[1, 2], s=FAST)
    off, other = torch.zeros(2, 24), torch.randn(2, 24, 7)
    alone = probabilities(nets["audiovisual"], vision, audio, vision_weight=off)
    assert torch.equal(alone, probabilities(nets["audiovisual"], other, audio, vision_weight=off))
    assert torch.equal(probabilities(nets["audiovisual"], vision, audio, vision_weight=torch.ones(2, 24)),
                       probabilities(nets["audiovisual"], vision, audio))
    half = probabilities(nets["audiovisual"], vision, audio, vision_weight=torch.full((2, 24), 0.5))
    assert not torch.equal(half, alone)
