"""``soc-bench``: the paper's experiments as data, a resumable runner, figures and reports."""
