"""Material classification on a small synthetic world where each modality alone is ambiguous: the
scores, the fitted inputs, the learning curve, its reproducibility and the saved classifier."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.errors import ClassifierError, DatasetError
from caver_cli.store import Sample, SampleStore
from caver_cli.tasks import classify as C
from caver_cli.tasks import classify_plots as P
from caver_cli.tasks import classify_saved as saved
from caver_cli.vision.features import COMPONENTS
from tests.conftest import make_sample

SR = 44100
#: object -> (look, material, position). The two mugs look alike (vision confuses ceramic and plastic);
#: ceramic and glass sound alike (audio confuses them); together every material is clear.
OBJECTS = {
    "white-ceramic-mug": ("mug", "ceramic", (0.40, -0.20, 0.70)),
    "white-plastic-mug": ("mug", "plastic", (0.40, 0.20, 0.70)),
    "glass-jar": ("jar", "glass", (0.55, 0.00, 0.72)),
    "board": ("board", "wood", (0.65, -0.15, 0.64)),
    "can": ("can", "metal", (0.65, 0.15, 0.70)),
    "mat": ("mat", "rubber", (0.30, 0.00, 0.63)),
}
#: material -> (mode frequency Hz, decay 1/s)
SOUNDS = {"ceramic": (3200.0, 40.0), "glass": (3300.0, 42.0), "plastic": (1400.0, 160.0),
          "wood": (800.0, 120.0), "metal": (6000.0, 12.0), "rubber": (300.0, 400.0)}


def recording(material: str, rng: np.random.Generator, *, length_s: float = 0.3) -> np.ndarray:
    """A strike 0.1 s into a noisy recording: two damped modes of the material, jittered."""
    f, d = SOUNDS[material]
    t = np.arange(int(length_s * SR)) / SR
    y = rng.normal(scale=1e-3, size=t.size)
    tt = np.clip(t - 0.1, 0, None)
    on = t >= 0.1
    for ratio, gain in ((1.0, 1.0), (2.7, 0.4)):
        freq = f * ratio * rng.uniform(0.93, 1.07)
        y += on * gain * np.exp(-d * rng.uniform(0.8, 1.25) * tt) * np.sin(2 * np.pi * freq * tt)
    return (0.5 * y / np.abs(y).max()).astype(np.float32)


def strike(i: int, obj: str, rng: np.random.Generator, centres: dict[str, np.ndarray], audio_cfg) -> Sample:
    from caver_cli.audio.impact import process_recording

    look, material, position = OBJECTS[obj]
    impact = process_recording(recording(material, rng), SR, audio_cfg)
    return Sample(ok=True, scene=f"s{i % 2}", scene_index=i % 2, step=i, strategy="curious", t_start=i, t_end=i,
                  object=obj, part="body", material=material,
                  point=np.asarray(position) + rng.normal(scale=0.01, size=3),
                  visual={c: (centres[look][k] + rng.normal(scale=0.6, size=8)).astype(np.float32)
                          for k, c in enumerate(COMPONENTS)},
                  clip=impact.clip, mcep=impact.mcep, peak=impact.peak)


def make_world(folder: Path, *, n: int = 60, n_test: int = 36, seed: int = 0,
               labelled: bool = True) -> tuple[Path, Path]:
    """An exploration store of ``n`` strikes (every 7th a failed attempt) and a test-set file."""
    rng = np.random.default_rng(seed)
    looks = sorted({look for look, _, _ in OBJECTS.values()})
    centres = {look: np.random.default_rng([99, i]).normal(scale=2.0, size=(5, 8)) for i, look in enumerate(looks)}
    audio_cfg = load_config().audio
    names = sorted(OBJECTS)
    store_path, test_path = folder / "world.h5", folder / "world-test.h5"
    with SampleStore.create(store_path, config={"audio": {"sample_rate": SR}}, seed=seed,
                            run={"environment": "toyroom", "strategy": "curious"}) as store:
        for i in range(n + n // 6):
            if i % 7 == 6:
                store.append(Sample(ok=False, scene="s0", scene_index=0, step=i, strategy="curious", t_start=i,
                                    t_end=i, failure="no_path"))
            else:
                sample = strike(i, names[i % len(names)], rng, centres, audio_cfg)
                if not labelled:
                    sample.material = ""
                store.append(sample)
            store.commit()
    tests = [strike(j, names[j % len(names)], rng, centres, audio_cfg) for j in range(n_test)]
    with SampleStore.create(test_path, config={}, seed=seed, run={"kind": "testset"}) as holder:
        holder.put_testset("toyroom", tests, {"environment": "toyroom"})
    return store_path, test_path


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    folder = tmp_path_factory.mktemp("classify-world")
    store, test = make_world(folder)
    train = C.load_store(store, default_sr=SR)
    with SampleStore.open(test) as holder:
        test_set = C.load_test(holder.testset("toyroom"), sr=SR)
    return {"store": store, "test": test, "train": train, "test_set": test_set, "folder": folder}


# ---------------------------------------------------------------------- scores
def test_balanced_accuracy_is_mean_recall_over_the_classes_in_the_test_set():
    truth = np.array([0, 0, 0, 0, 1, 1, 2, 2])
    predicted = np.array([0, 0, 0, 1, 1, 1, 5, 2])  # recalls 3/4, 1, 1/2; class 5 never true: not averaged
    assert C.balanced_accuracy(truth, predicted) == pytest.approx((0.75 + 1 + 0.5) / 3)


def test_random_baseline_is_the_expected_score_of_a_uniform_guess():
    rng = np.random.default_rng(0)
    train, test = np.array([0, 0, 1, 3]), np.array([0, 1, 1, 2, 2, 2])
    guesses = rng.choice(np.unique(train), size=(20_000, len(test)))  # uniform among the training classes
    recalls = [(guesses[:, test == c] == c).mean(axis=1) for c in np.unique(test)]
    assert C.random_baseline(train, test) == pytest.approx(2 / 9)
    assert np.mean(recalls) == pytest.approx(2 / 9, abs=0.005)
    assert C.balanced_accuracy(test, guesses[0]) == pytest.approx(np.mean([r[0] for r in recalls]))


def test_confusion_counts_true_rows_against_predicted_columns():
    m = C.confusion(np.array([0, 0, 1]), np.array([0, 2, 1]))
    assert m.shape == (6, 6) and m[0, 0] == 1 and m[0, 2] == 1 and m[1, 1] == 1 and m.sum() == 3


# ---------------------------------------------------------------------- inputs
def test_vision_input_is_a_rotation_of_the_training_samples_fitted_on_them_alone():
    rng = np.random.default_rng(1)
    visual = {"a": rng.normal(size=(12, 40)), "b": 5.0 * rng.normal(size=(12, 3))}
    vi = C.VisionInput.fit(visual)
    assert vi.width == 11  # centred: rank n - 1
    np.testing.assert_allclose(vi.basis.T @ vi.basis, np.eye(11), atol=1e-9)
    z = vi.transform(visual).astype(np.float64)
    standard = np.concatenate([(visual[c] - visual[c].mean(0)) / vi.scale[c] for c in ("a", "b")], axis=1)
    d_in = np.linalg.norm(standard[:, None] - standard[None], axis=2)
    d_out = np.linalg.norm(z[:, None] - z[None], axis=2) * vi.coordinate_scale
    np.testing.assert_allclose(d_out, d_in, rtol=1e-4, atol=1e-6)  # distances kept: nothing of them is lost
    # each component weighs the same whatever its width and scale
    assert vi.scale["b"] == pytest.approx(np.sqrt(np.mean(np.sum((visual["b"] - visual["b"].mean(0)) ** 2, 1))))
    other = {"a": rng.normal(size=(5, 40)), "b": rng.normal(size=(5, 3))}
    before = vi.basis.copy()
    vi.transform(other)
    assert np.array_equal(vi.basis, before)


def test_identical_training_samples_give_a_constant_input():
    visual = {"a": np.ones((4, 6))}
    vi = C.VisionInput.fit(visual)
    assert vi.width == 1 and np.all(vi.transform(visual) == 0)


def _hull_distance(point: np.ndarray, rows: np.ndarray) -> float:
    """Distance of ``point`` from the affine hull of ``rows``, by least squares (the slow, plain way)."""
    directions = (rows[1:] - rows[0]).T
    coefficients = np.linalg.lstsq(directions, point - rows[0], rcond=None)[0]
    return float(np.linalg.norm(point - rows[0] - directions @ coefficients))


def test_leave_one_out_distances_are_each_looks_distance_from_the_others_hull():
    rng = np.random.default_rng(2)
    visual = {"a": rng.normal(size=(12, 40)), "b": 5.0 * rng.normal(size=(12, 3))}
    vi = C.VisionInput.fit(visual)
    x = np.concatenate([(visual[c] - vi.mean[c]) / vi.scale[c] for c in ("a", "b")], axis=1)
    expected = [_hull_distance(x[i], np.delete(x, i, axis=0)) for i in range(12)]
    np.testing.assert_allclose(vi.reference_distances, expected, rtol=1e-6)
    # a duplicated look lies in the hull of the others (itself), as does every look with more looks than dims
    visual["a"][5], visual["b"][5] = visual["a"][4], visual["b"][4]
    duplicated = C.VisionInput.fit(visual).reference_distances
    assert duplicated[4] == duplicated[5] == 0 and np.all(np.delete(duplicated, [4, 5]) > 0)
    crowded = C.VisionInput.fit({"a": rng.normal(size=(30, 6))})
    assert np.all(crowded.reference_distances == 0)
    assert np.all(crowded.typicality({"a": rng.normal(size=(4, 6))}) == 1)  # nothing can lie outside the hull
    alone = C.VisionInput.fit({"a": rng.normal(size=(1, 6))})
    assert np.all(alone.typicality({"a": rng.normal(size=(3, 6))}) == 1)


def test_typicality_is_the_conformal_p_value_of_a_looks_distance():
    rng = np.random.default_rng(3)
    visual = {"a": rng.normal(size=(19, 60))}
    vi = C.VisionInput.fit(visual)
    assert np.all(vi.typicality(visual) == 1)  # a training look lies in the hull: as typical as can be
    far = {"a": 100.0 * rng.normal(size=(2, 60))}
    np.testing.assert_allclose(vi.typicality(far), 1 / 20)  # farther than every training look from the others
    between = {"a": visual["a"][:1] + 0.5 * rng.normal(size=(1, 60))}
    x = (between["a"] - vi.mean["a"]) / vi.scale["a"]
    distance = np.linalg.norm(x - (x @ vi.basis) @ vi.basis.T)
    assert vi.typicality(between)[0] == (1 + np.sum(vi.reference_distances >= distance)) / 20


def test_the_vision_weight_falls_with_typicality_below_alpha(world):
    trained = C.train_runs([world["train"].take(np.arange(20))], [0])
    looks = world["test_set"].take(np.arange(3)).visual
    far = {c: 100.0 + v for c, v in looks.items()}
    assert trained.novelty_alpha == 0.1
    np.testing.assert_allclose(trained.vision_weight([far])[0], (1 / 21) / 0.1, rtol=1e-6)
    p = trained.vision_inputs[0].typicality(looks)
    np.testing.assert_allclose(trained.vision_weight([looks])[0], np.minimum(1, p / 0.1), rtol=1e-6)
    trained.novelty_alpha = 0.0
    assert trained.vision_weight([far]).shape == (1, 3) and np.all(trained.vision_weight([far]) == 1)


def test_audio_input_standardises_each_channel_with_training_statistics():
    rng = np.random.default_rng(2)
    audio = rng.normal(loc=np.arange(96)[None, :, None], scale=3.0, size=(10, 96, 19))
    ai = C.AudioInput.fit(audio)
    out = ai.transform(audio)
    np.testing.assert_allclose(out.mean(axis=(0, 2)), 0, atol=1e-5)
    np.testing.assert_allclose(out.std(axis=(0, 2)), 1, atol=1e-4)


# ---------------------------------------------------------------------- loading
def test_store_strikes_are_the_labelled_successes_with_audio_features(world):
    train = world["train"]
    assert len(train) == 60 and train.audio.shape == (60, 96, 19) and train.unlabelled == 0
    assert set(train.class_counts()) == set(C.CLASSES)
    with SampleStore.open(world["store"]) as store:
        assert np.all(store.column("ok")[train.rows])
        assert [C.CLASSES[i] for i in train.labels] == store.column("material")[train.rows].tolist()
        clips, peaks = store.column("audio/clip")[train.rows[:2]], store.column("peak")[train.rows[:2]]
    # the features describe each clip at its recorded level: a strike 20 dB quieter has log-mel bands
    # (dB re full scale, channels 32..95; above librosa's -100 dB floor) 20 dB lower and the same chroma
    loud = C.audio_features(clips, peaks, train.sample_rate)
    np.testing.assert_array_equal(loud, train.audio[:2])
    quiet = C.audio_features(clips, peaks / 10.0, train.sample_rate)
    above_floor = loud[:, 32:] > -70.0
    assert above_floor.mean() > 0.5
    np.testing.assert_allclose(quiet[:, 32:][above_floor], loud[:, 32:][above_floor] - 20.0, atol=1e-3)
    np.testing.assert_allclose(quiet[:, 20:32], loud[:, 20:32], atol=1e-4)
    # the audio network pools over thirds of the clip: a clip with fewer frames than that is refused
    with pytest.raises(ClassifierError, match="give 4 feature frames, the audio classifier needs 5") as info:
        C.audio_features(clips[:, :1000], peaks, train.sample_rate)
    assert "audio.post_peak_s" in info.value.hint


def test_labels_csv_labels_a_store_without_materials(tmp_path):
    store, _ = make_world(tmp_path, n=12, n_test=2, labelled=False)
    with pytest.raises(ClassifierError, match="no material labels"):
        C.load_store(store, default_sr=SR)
    with SampleStore.open(store) as s:
        ok = np.flatnonzero(s.column("ok"))
    csv = tmp_path / "labels.csv"
    csv.write_text("row,material\n" + "".join(f"{r},{'wood' if r % 2 else 'Glass'}\n" for r in ok[:5]))
    strikes = C.load_store(store, default_sr=SR, labels=csv)
    assert len(strikes) == 5 and strikes.unlabelled == len(ok) - 5
    assert [C.CLASSES[i] for i in strikes.labels] == ["wood" if r % 2 else "glass" for r in ok[:5]]


@pytest.mark.parametrize("content, message", [
    ("row,material\n0,cardboard\n", "unknown material 'cardboard'"),
    ("row,material\nx,wood\n", "row 'x' is not an integer"),
    ("row,material\n999,wood\n", "row 999 is not in the store"),
    ("row,material\n6,wood\n", "row 6 is a failed attempt, with no strike to learn from"),
    ("sample,label\n0,wood\n", "needs the columns row, material"),
])
def test_labels_csv_errors_name_file_line_and_fix(tmp_path, world, content, message):
    csv = tmp_path / "labels.csv"
    csv.write_text(content)
    with pytest.raises(DatasetError, match=message) as err:
        C.load_store(world["store"], default_sr=SR, labels=csv)
    assert str(csv) in err.value.one_line() and "\n" not in err.value.one_line()


# ---------------------------------------------------------------------- the curve
@pytest.fixture(scope="module")
def curve(world):
    return C.learning_curve(world["train"], world["test_set"], runs=4, steps=[6, 20, 60, 500], seed=3)


def test_curve_shapes_steps_and_baseline(curve):
    assert curve.steps == [6, 20, 60] and curve.skipped_steps == [500]
    assert all(v.shape == (3, 4) for v in curve.accuracy.values()) and curve.random.shape == (3, 4)
    assert np.all((curve.random > 0) & (curve.random <= 1 / 6 + 1e-12))
    np.testing.assert_allclose(curve.random[-1], 1 / 6)  # all six classes in training: a sixth
    assert curve.confusion.sum() == 4 * 36  # final k, summed over the runs
    # 6 looks cannot call a look novel (typicality >= 1/7 > 0.1); 20 leave most of the 40 visual
    # dimensions outside their hull, and some test looks beyond every training look; 60 fill them
    assert curve.vision_discounted.shape == (3,) and curve.vision_discounted[0] == 0
    assert 0 < curve.vision_discounted[1] < 0.5 and curve.vision_discounted[-1] == 0


def test_audiovisual_resolves_what_each_modality_alone_confuses(curve):
    final = {kind: v[-1].mean() for kind, v in curve.accuracy.items()}
    assert final["audiovisual"] > 0.93
    assert final["vision"] < 0.85 and final["audio"] < 0.92  # the designed ambiguities
    assert final["audiovisual"] > max(final["vision"], final["audio"]) + 0.04
    assert curve.accuracy["audiovisual"][-1].mean() > curve.accuracy["audiovisual"][0].mean()
    recall = dict(zip(C.CLASSES, np.diag(curve.confusion) / curve.confusion.sum(axis=1)))
    assert recall["metal"] == recall["wood"] == recall["rubber"] == 1.0  # no modality confuses these
    assert recall["plastic"] > 0.9 and recall["glass"] > 0.9  # each confused by one modality only
    assert recall["ceramic"] > 0.5  # confused by both (with plastic by vision, with glass by audio)


def test_same_seed_same_accuracy_to_the_last_digit(world, curve):
    again = C.learning_curve(world["train"], world["test_set"], runs=4, steps=[6, 20, 60], seed=3)
    for kind in curve.accuracy:
        assert np.array_equal(again.accuracy[kind], curve.accuracy[kind])
    assert np.array_equal(again.confusion, curve.confusion)
    other = C.learning_curve(world["train"], world["test_set"], runs=4, steps=[6], seed=4)
    assert not np.array_equal(other.accuracy["audiovisual"][0], curve.accuracy["audiovisual"][0])


def test_run_orders_depend_on_seed_and_run_only():
    a = C.run_orders(30, 3, seed=1)
    b = C.run_orders(30, 5, seed=1)
    assert all(np.array_equal(x, y) for x, y in zip(a, b)) and not np.array_equal(a[0], a[1])
    assert sorted(a[0].tolist()) == list(range(30))


def test_summary_and_plots(curve, tmp_path):
    summary = C.summarise([curve, curve])
    assert [r["k"] for r in summary] == [6, 20, 60] and summary[0]["runs"] == 8
    row = summary[-1]
    assert row["audiovisual"]["mean"] == pytest.approx(curve.accuracy["audiovisual"][-1].mean())
    assert row["audiovisual"]["min"] <= row["audiovisual"]["mean"] <= row["audiovisual"]["max"]
    assert P.plot_curves(summary, tmp_path / "c.png").stat().st_size > 20_000
    assert P.plot_confusion([curve], tmp_path / "m.png").stat().st_size > 20_000


def test_too_few_samples_for_every_step_is_one_clear_error(world):
    with pytest.raises(ClassifierError, match="fewer than every step"):
        C.learning_curve(world["train"], world["test_set"], runs=1, steps=[100, 200], seed=0)


def test_a_test_set_of_another_backbone_is_refused(world):
    test = world["test_set"]
    wide = C.Strikes(visual={c: np.zeros((len(test), 16), np.float32) for c in test.visual}, audio=test.audio,
                     labels=test.labels, rows=test.rows, points=test.points, environment="x", source="wide",
                     sample_rate=SR)
    with pytest.raises(ClassifierError, match="different 'obj_crop' widths"):
        C.learning_curve(world["train"], wide, runs=1, steps=[10], seed=0)


# ---------------------------------------------------------------------- the saved classifier
def test_saved_classifier_loads_with_weights_only_and_predicts_the_same(world, tmp_path):
    import torch

    model = saved.train_classifier(world["train"], seed=0)
    path = saved.save_classifier(model, tmp_path / "m.pt")
    raw = torch.load(path, weights_only=True)
    assert raw["format"] == saved.MODEL_FORMAT and raw["classes"] == list(C.CLASSES)
    loaded = saved.load_classifier(path)
    test = world["test_set"]
    for visual in (None, test.visual):
        kind, p = model.predict(test.audio, visual)
        kind2, p2 = loaded.predict(test.audio, visual)
        assert kind == kind2 and np.array_equal(p, p2)
    kind, p = loaded.predict(test.audio, test.visual)
    assert kind == "audiovisual" and C.balanced_accuracy(test.labels, p.argmax(1)) > 0.9
    np.testing.assert_array_equal(loaded.trained.vision_inputs[0].reference_distances,
                                  model.trained.vision_inputs[0].reference_distances)
    typicality, weight = loaded.look(test.visual)
    assert typicality.shape == weight.shape == (len(test),) and np.all((weight > 0) & (weight <= 1))
    np.testing.assert_allclose(p.sum(axis=1), 1, rtol=1e-5)


def test_loading_something_else_is_one_clear_error(world, tmp_path):
    import torch

    with pytest.raises(ClassifierError, match="no model file"):
        saved.load_classifier(tmp_path / "missing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file at all")
    with pytest.raises(ClassifierError, match="not a readable torch file"):
        saved.load_classifier(junk)
    with pytest.raises(ClassifierError, match="is a CAVER store, not a classifier") as info:
        saved.load_classifier(world["store"])
    assert "caver classify train" in info.value.hint
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(ClassifierError, match="not a CAVER material classifier"):
        saved.load_classifier(other)
    older = tmp_path / "older.pt"
    torch.save({"format": saved.MODEL_FORMAT, "version": saved.MODEL_VERSION - 1}, older)
    with pytest.raises(ClassifierError, match=f"format version {saved.MODEL_VERSION - 1}") as info:
        saved.load_classifier(older)
    assert "Retrain it" in info.value.hint


def test_a_test_set_of_another_environment_or_backbone_is_refused(world, tmp_path):
    from caver_cli.errors import StoreError
    from caver_cli.tasks.testset import check_testset_matches

    with SampleStore.open(world["test"]) as holder:
        table = holder.testset("toyroom")
    with SampleStore.open(world["store"]) as store:
        check_testset_matches(store, table)
        garage = dataclasses.replace(table, meta={**table.meta, "environment": "garage"})
        with pytest.raises(StoreError, match="is of environment 'garage', not of"):
            check_testset_matches(store, garage)
    other = tmp_path / "random-backbone.h5"
    with SampleStore.create(other, config={"vision": {"backbone": "random", "input_size": 112}}, seed=0,
                            run={"environment": "toyroom"}):
        pass
    wide = dataclasses.replace(table, meta={**table.meta, "features": {"backbone": "mobilenet_v2",
                                                                       "input_size": 224}})
    with SampleStore.open(other) as store, pytest.raises(StoreError, match="backbone 'mobilenet_v2' vs 'random'"):
        check_testset_matches(store, wide)
    samples_only = tmp_path / "fit-weights-samples.h5"  # what fit-weights --save-samples writes
    SampleStore.create(samples_only, config={}, seed=0, run={"source": "fit-weights"}).close()
    with SampleStore.open(samples_only) as store, pytest.raises(StoreError, match="records no environment"):
        check_testset_matches(store, table)


def test_every_test_set_given_is_used(world, tmp_path):
    garage = tmp_path / "garage-test.h5"
    with SampleStore.create(garage, config={}, seed=0, run={"kind": "testset"}) as holder:
        holder.put_testset("garage", [make_sample(i, fail_every=0) for i in range(2)], {"environment": "garage"})
    with pytest.raises(ClassifierError, match="no store given explored environment 'garage'"):
        C.match_testsets([world["store"]], [str(world["test"]), str(garage)])
    with pytest.raises(ClassifierError, match="two of the test sets given are of one environment"):
        C.match_testsets([world["store"]], [str(world["test"]), str(world["test"])])
