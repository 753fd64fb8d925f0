"""The closed-loop kernel reproduces recorded runs bit for bit (method.md §11; design.md §2 digest).

The expected fingerprints below were produced by :func:`fingerprint` on the kernel as it stood before the
speed work of issue 12 (commit 4f67493, ``omr_core/_kernel.py`` composing the paper modules with per-call
``np.empty`` buffers), with ``python -c "from tests.core.test_kernel_golden import regenerate; regenerate()"``.
They were checked to be the same with ``NUMBA_DISABLE_JIT=1`` (plain Python floats and libm), so every
rewrite of the kernel for speed must keep the operation order of each equation: a change in the last bit of
any step changes the digest. Regenerate them only for a deliberate change of the numerics, and say why in the
commit.

The fingerprints depend on the machine as well: on an AMD EPYC (AVX2 and FMA, no AVX-512) the kernel of
6f15ff9 itself gives other ones than those it recorded (``GOLDEN``), in all of the runs (the end state of one
run excepted), with or without numba's JIT. So each machine class has its table, every table produced there by
the kernel of 6f15ff9, and a run must match the table of one of them: a change of the numerics matches none.
A machine of another class fails here until its table is added, after checking in a worktree of 6f15ff9 that
the recording kernel gives the same fingerprints there as the kernel under test.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from omr_core.engine import Simulation

from .helpers import preset, run

# (preset, horizon [s]) -> (digest of (q, ω), SHA-256 of the recorded rows, SHA-256 of the lanes' end state).
GOLDEN = {
    ("fig8_figure_eight", 0.3): (
        "60b86adc0871d2755644729ef185dfb971ba380f9e7f9977ee36891f4805736b",
        "2e8e0bdef6c34024e9d6f147eefed76f4ab2d6376e5a9926b657e7ea865d8a6a",
        "dc58215de6fa43584bd82b038888bca48a804a70e01b435b3647c47e125cbb6e",
    ),
    ("fig12_large_figure_eight", 0.3): (
        "eed25417d41d56a4ebcf37d14283f5e27148db319991588ad9fedbd6f0ea5acf",
        "036adb16ac3834be6127d9c4877f00714465b1c7eeb94afee7f0bbb53dec5fb8",
        "9238d86419dffc7c8731097e252cb37ad453f3721dd84ce5cfaa5eef79094889",
    ),
    ("fig12_large_figure_eight", 2.1): (
        "8b1e43f9ab53a03e50178f6c39a8ae44dd8c62fcb38290c7687a5c559e9e5066",
        "ad7a4ac89d04d3ec6138b30ff1b514c85d96af8d0e452a952ab9b987b3c7c244",
        "0eea99b7bad7f944d671a0fecdd0e74f8e36743169f80b7f7c73a215d3887216",
    ),
    ("fig15_line_preview", 0.3): (
        "fa4ea6313d5db4364daaee38f730f210a0dbe14fb4eef6ab73442c939f328fce",
        "ff6e66911f8c36772490248bf1e41d8b58bf81d225a32288e88b331741f5a9af",
        "321b8b1b3f825da7404bf8e4481012e0ca6bb323bc8e0486c57e5249002c6e10",
    ),
    ("fig16_circle_preview", 0.3): (
        "d36161a832240c182b03180488669d4bab509052fa6f213d0f732ba6d47a29f6",
        "64eafe4834d1e20c56d74adc35509eeafd25613d637de2888defb5db6ef4e626",
        "84b0276c2d17ebec5a790aef9bcc6850c0f9cfc1ccedf054569244477479995a",
    ),
}
GOLDEN_SLOW = {
    ("fig8_figure_eight", 5.0): (
        "133298a29db451541e7aa66fcabf092cf00ba9c5b1d3930d283690653557fab1",
        "84dde6355c14cc40e3acf82793492e55ab0d6170d4efcaf1cf6e81ae4921e986",
        "00ae891a8ec071a6b9b7d225bed8f80b207144ebb1ecc062f718dc6c37b204dc",
    ),
    ("fig12_large_figure_eight", 15.0): (
        "c07a39d03ef094472d2b8634d1123b2b44d9ca57585fcbaa4edbf68f42153643",
        "6fe4624752b65bc01c10e15968335feac1ad12813d0e7dc2c30d570efc336ceb",
        "a53c20c7295aaeddd378417ba017c65037b9029a44d787b0100d763506441519",
    ),
    ("fig15_line_preview", 3.0): (
        "71e37499b6d1c311a3296e1701b35dc3b17757a5d4c941b6aeac6ad44edd4512",
        "cb5ee50f06eb05554b170f0753556e07ec15c8ff483b0cf8a655647560b013b3",
        "ff92cd82882fa6e14884fd3f1f1697ae8704021435ff181694fd59cd8d7f0ec9",
    ),
    ("fig16_circle_preview", 4.0): (
        "0b7383d30e379734db5bcc2fae5e01b14c4f7db92263adae243de94be225fa69",
        "e153824f52c5ad4c06b8f2be049ac92726de35d89acdeb825f354a2717a556d2",
        "d35cb58aa9dcd62b7777983653226edfde4fdfcd9ecabf836c82a6748fde39b2",
    ),
}
# The same cases on an AMD EPYC with AVX2 and FMA but no AVX-512 (numpy 2.4.6, numba 0.68.1, llvmlite 0.50.0),
# produced there by the kernel of 6f15ff9 and by the kernel as it stands, identically.
GOLDEN_AVX2 = {
    ("fig8_figure_eight", 0.3): (
        "c31fb1fa6bff8265c6c3a6d6867e9570057e29a12aeba9366c5dedcc2f0e2bde",
        "180b407c43b0e5cfd03c8ee3436bd5ac38a92809a8093711d2f46301edd441ab",
        "639e8e2153de84552eed3e88b63d57c946650ea4b85650c1e8cdc5a0b6b3ecc1",
    ),
    ("fig12_large_figure_eight", 0.3): (
        "974f100a3c0712f77bb89cf14f174cfde2b0b02b930dda34f92720cd2be69737",
        "a3cf2ee7cfa29372b7622b48f389e49ebaf4797f378a855f5f1333145fc73a2b",
        "9238d86419dffc7c8731097e252cb37ad453f3721dd84ce5cfaa5eef79094889",
    ),
    ("fig12_large_figure_eight", 2.1): (
        "6850845d5ad8a5148a4dd6eb387c140fabe57e3a870bfc6221fddce3b57f3a16",
        "b9afebda50cee00c7096f5754df7bf763bbd770307c402c4618b3c3f1f86ef49",
        "a1bd43f81b1526ea3e562f01f53f959527ff775e5e78d3fb7cd820d829928458",
    ),
    ("fig15_line_preview", 0.3): (
        "648109176620bc808c42df7e2c7ce6eaa57e3a0afe861747fe29029b69d4dcf7",
        "49c9fc5803ac8c53d97d4a16503ab2b6795e7d9835b833df988ecfcafd63cb64",
        "55919baea5c367dfb7a55237d5904a8410f94786db3e100df88251fb5d76e4a3",
    ),
    ("fig16_circle_preview", 0.3): (
        "7d39d6ddaf05b7df807c08901d71be754a0bbb7fbcbb39fc1cde784e6c69bedd",
        "3ca8deabb7b2749746bf912d38931a11337ba90eead5372b1a2b3c99410d73c7",
        "d834bf5eed1dcd279108b65b7541b69803fd30d7d92805b1f18a56adf57ede09",
    ),
}
GOLDEN_SLOW_AVX2 = {
    ("fig8_figure_eight", 5.0): (
        "daa989438c2ce462be4791f019b36b6b67a51a9c78aec89682e1eaa105af20b3",
        "d3e7faae4cf9734eb9bb6b8a94af981ba7fcd2c3ae105e4138a312516e37c8b3",
        "31bc903be3f72881f7c9b901cf85c05aed051b37968f5f0601ed69b77b27f68a",
    ),
    ("fig12_large_figure_eight", 15.0): (
        "5502ae3763702703aa0b5f06b3be2e7f39137a0c1bb3139a4b2859fd8f577bbd",
        "4175af66f5d84794a0b3b05070950bd13fd49975f7805478ae97eee9f0a25462",
        "154a5b42be7244ed813df84205c440a5a0ffe1efea07817d4d9f8f204e6d2fb8",
    ),
    ("fig15_line_preview", 3.0): (
        "592740f781984429ab68b911b09da3267feca89bd0bebcd7b7c0a14c6ef746df",
        "f116eca1898f6649df05e8cd82cbb620b6e895c759e74ee6e3f8d5ded9c13d3b",
        "888edc98072065fc91be25cdbe9a616e5e011b747fe777572844fff790524c4b",
    ),
    ("fig16_circle_preview", 4.0): (
        "14df36e9c5a44eadd360d00d1cf956667ce481e0165d3662df8d89317a3e3c78",
        "44cad782d86771eb4a72342dc720b51138263ce2bdc87f208e5c578fc660ead5",
        "9681e0c724ab5c7bab0045bd1a419daad5b8cb1e0c5dbbe6d516c32aaaeafc54",
    ),
}


def _sha(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype="<f8" if a.dtype.kind == "f" else "<i8").tobytes())
    return h.hexdigest()


def fingerprint(sim: Simulation) -> tuple[str, str, str]:
    """Digest, recorded rows and every lane's end state (pose, ω, accumulators, rule bases) as SHA-256."""
    ends = []
    for lane in sim.lanes:
        ends += [lane.state, lane.omega_d_prev, lane.tau_prev, lane.acc, *lane.rules.values()]
    return sim.digest(), _sha(sim.recorder.rows), _sha(*ends)


def regenerate() -> None:
    """Print the fingerprints of every case (used once, before the kernel was rewritten)."""
    for case in {**GOLDEN, **GOLDEN_SLOW}:
        print(f"    {case!r}: {fingerprint(run(preset(case[0], horizon=case[1])))!r},")


@pytest.mark.parametrize("case", list(GOLDEN))
def test_kernel_reproduces_recorded_runs(case):
    """Digest, samples and end state of short runs of four presets are bit-identical to the recorded ones."""
    assert fingerprint(run(preset(case[0], horizon=case[1]))) in (GOLDEN[case], GOLDEN_AVX2[case])


@pytest.mark.slow
@pytest.mark.parametrize("case", list(GOLDEN_SLOW))
def test_kernel_reproduces_recorded_long_runs(case):
    """The same over seconds of simulated time: rule growth to ~20 rules, preview plans, many chunks."""
    assert fingerprint(run(preset(case[0], horizon=case[1]))) in (GOLDEN_SLOW[case], GOLDEN_SLOW_AVX2[case])
