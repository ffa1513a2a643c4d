"""A signal that lands inside an import is still an interruption, not an internal error."""

from __future__ import annotations

import signal

from pathfollow.cli import _app


def test_an_exception_after_a_signal_reports_the_interruption(capsys, monkeypatch):
    # Python turns an exception raised while an extension module initializes into its own
    # ImportError ("initialization failed"): the handler's Interrupted is lost, the signal
    # is not.
    monkeypatch.setattr(_app, "SIGNALLED", [signal.SIGINT])
    code = _app.report(ImportError("initialization failed"), debug=False)
    assert code == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "internal error" not in err


def test_without_a_signal_it_stays_an_internal_error(capsys, monkeypatch):
    monkeypatch.setattr(_app, "SIGNALLED", [])
    assert _app.report(ImportError("initialization failed"), debug=False) == 1
    assert "internal error: ImportError" in capsys.readouterr().err
