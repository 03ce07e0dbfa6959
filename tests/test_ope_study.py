"""The OPE bias/variance study: outputs, and DM's herding bias against DR."""

from mjx_bite import ope_study


def test_study_writes_tables_and_shows_herding(tmp_path):
    mean_loss, food = ope_study.synthetic_truth(0, num_foods=3, per_food=60)
    df = ope_study.run_study(mean_loss, food, [2000], 40, 0, tmp_path, chunk=20)
    for ext in ("csv", "md", "png"):
        assert (tmp_path / f"ope_bias_variance.{ext}").stat().st_size > 0
    inst = df[df.target == "instance"].set_index("estimator")
    assert abs(inst.bias["dm"]) > 4 * inst.bias_se["dm"]  # herding: biased
    assert abs(inst.bias["dr"]) < abs(inst.bias["dm"]) / 3
