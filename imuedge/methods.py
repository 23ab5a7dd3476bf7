"""The names of the restoration methods the commands offer (torch-free, so arguments are checked early)."""

#: Rows of ``imuedge-eval`` (:func:`imuedge.evaluation.make_method`).
EVAL_METHODS = ("sharp", "blurred", "wiener", "hl", "checkpoint")
#: Methods of ``imuedge-deblur`` (:func:`imuedge.real.make_restorer`).
REAL_METHODS = ("blurred", "wiener", "hl", "tls", "checkpoint")
