import numpy as np
import pytest

import freemo
from conftest import SPEECH, TEXTGRID, capsule_owned


def as_string(codes):
    return "".join(str(int(c)) for c in codes)


def test_switch_codes_equal_the_command_line(cli, speech):
    prosody = freemo.switch_codes(SPEECH)
    assert prosody.dtype == np.int32 and prosody.shape == (12,) and capsule_owned(prosody)
    assert as_string(prosody) == cli("switch", SPEECH).strip()
    keyword = freemo.switch_codes(SPEECH, textgrid=TEXTGRID)
    assert as_string(keyword) == cli("switch", SPEECH, "--textgrid", TEXTGRID).strip()
    assert as_string(freemo.switch_codes(SPEECH, "prosody:0.25")) == cli("switch", SPEECH, "--rate", 0.25).strip()
    np.testing.assert_array_equal(freemo.switch_codes(speech), prosody)
    np.testing.assert_array_equal(freemo.switch_codes(speech, "keyword", textgrid=TEXTGRID), keyword)


def test_other_detectors():
    assert as_string(freemo.switch_codes(SPEECH, "manual:0101010101010000")) == "010101010101"
    b = freemo.switch_codes(SPEECH, "bernoulli:0.5", seed=3)
    np.testing.assert_array_equal(b, freemo.switch_codes(SPEECH, "bernoulli:0.5", seed=3))
    assert set(b.tolist()) <= {0, 1}
    assert freemo.switch_codes(SPEECH, "bernoulli:1").sum() == 12
    assert freemo.switch_codes(SPEECH, "prosody:1").sum() == 12


def test_the_codes_drive_generate(model):
    codes = freemo.switch_codes(SPEECH, textgrid=TEXTGRID)
    np.testing.assert_array_equal(model.generate(SPEECH, codes, samples=1, seed=2),
                                  model.generate(SPEECH, "keyword", textgrid=TEXTGRID, samples=1, seed=2))


def test_errors(speech):
    with pytest.raises(ValueError, match="switch_codes: detector keyword needs the words: give textgrid=PATH"):
        freemo.switch_codes(speech, "keyword")
    with pytest.raises(ValueError, match="switch_codes: detector prosody:R needs a rate in \\(0, 1\\], got '2'"):
        freemo.switch_codes(speech, "prosody:2")
    with pytest.raises(ValueError, match="manual: gives 2 codes, the audio needs 12"):
        freemo.switch_codes(speech, "manual:01")
    with pytest.raises(ValueError, match="switch_codes: textgrid is used by detector='keyword' only"):
        freemo.switch_codes(speech, "prosody", textgrid=TEXTGRID)
    with pytest.raises(TypeError, match="detector must be a specification"):
        freemo.switch_codes(speech, 3.5)
    with pytest.raises(OSError, match="no_such.TextGrid"):
        freemo.switch_codes(speech, textgrid="no_such.TextGrid")
    with pytest.warns(UserWarning, match="spans 11.* s, the audio 5.0+ s"):
        freemo.switch_codes(speech[:80000], textgrid=TEXTGRID)
