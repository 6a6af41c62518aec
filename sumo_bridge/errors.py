"""User-facing errors: the CLI prints them as one line and exits with code 2."""


class UserError(Exception):
    """Bad input (file, name, value). The message says what, where, and what was expected."""


def did_you_mean(word, choices) -> str:
    """`` (did you mean 'st-smc'?)`` for a typo of one of ``choices`` (the closest by difflib's ratio, at
    least 0.6), else ""; for the end of an "unknown ..." message."""
    import difflib

    if not isinstance(word, str):
        return ""
    close = difflib.get_close_matches(word, [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def did_you_mean_all(words, choices) -> str:
    """:func:`did_you_mean` for several unknown words: `` (did you mean 'a' for 'b', ...?)``."""
    import difflib

    pairs = []
    for w in words:
        close = difflib.get_close_matches(str(w), [str(c) for c in choices], n=1, cutoff=0.6)
        if close:
            pairs.append(f"{close[0]!r} for {w!r}")
    return f" (did you mean {', '.join(pairs)}?)" if pairs else ""
