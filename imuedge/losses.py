"""Training losses of the deblurring network: eq. (12) on images, eqs. (13)–(14) on edges.

Every loss takes the list of estimates ``[f⁰, f¹, …, f^N]`` of :class:`imuedge.TLSDeblur`. The
stage weights follow the sums of eqs. (12) and (14), which run over ``f⁽²⁾ … f⁽ᵀ⁺¹⁾`` in the
paper's 1-based numbering: the last estimate has weight 1, the intermediate ones ``f¹ … f^{N−1}``
have weight ``μ = 0.8``, and the initial f-step ``f⁰`` has weight 0 (it has no learnable
parameters, so its term would only add a constant; ``include_initial=True`` gives it ``μ``).

Eq. (13) as printed takes the log of the ground truth; it is implemented as what it means, the
binary cross-entropy of the predicted edge probability ``p`` against the ground-truth edges ``e``:
``−[e log p + (1 − e) log(1 − p)]``. Ground truth is ``(B, 1, H, W)`` in [0, 1]; soft values (e.g.
the mean of several annotators) are used as they are. With ``balance=True`` the two terms are
weighted per image as in HED: positives by ``β = 1 − mean(e)`` and negatives by ``1 − β``.

``reduction="mean"`` (default) averages over pixels and images; ``"sum"`` sums over each image's
pixels and averages over images, the literal ``(1/J) Σ_j ‖·‖²`` of eqs. (12)–(13). They differ by
the factor ``H · W``.

:class:`DeblurLoss` is the one entry point: ``mode="none"`` is eq. (12), ``"output"`` the edge
loss of the final estimate only, ``"all"`` eq. (14).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from imuedge._checks import check_choice, check_int, check_number, check_same_device_dtype, check_shape, check_tensor
from imuedge.edges import CannyEdgeHead

LOSS_MODES = ("none", "output", "all")
EDGE_MODES = ("output", "all")
REDUCTIONS = ("mean", "sum")


def stage_weights(num_estimates: int, mu: float = 0.8, mode: str = "all", include_initial: bool = False) -> list[float]:
    """Weights of ``[f⁰, …, f^N]`` in eqs. (12) and (14) (module docstring).

    Args:
        num_estimates: ``N + 1``.
        mu: weight of the intermediate estimates.
        mode: ``"all"`` (every stage) or ``"output"`` (the last only).
        include_initial: weight ``f⁰`` by ``mu`` too.

    Examples:
        >>> stage_weights(5)
        [0.0, 0.8, 0.8, 0.8, 1.0]
        >>> stage_weights(5, mode="output")
        [0.0, 0.0, 0.0, 0.0, 1.0]
    """
    if num_estimates < 1:
        raise ValueError(f"estimates must hold at least one image, got {num_estimates}")
    check_choice("mode", mode, EDGE_MODES)
    mu = check_number("mu", mu, inclusive=True)
    if mode == "output":
        return [0.0] * (num_estimates - 1) + [1.0]
    weights = [mu] * (num_estimates - 1) + [1.0]
    if num_estimates > 1 and not include_initial:
        weights[0] = 0.0
    return weights


def _check_estimates(estimates: Sequence[torch.Tensor], target_name: str, target: torch.Tensor) -> None:
    if isinstance(estimates, torch.Tensor) or not isinstance(estimates, Sequence) or len(estimates) == 0:
        raise TypeError(f"estimates must be a non-empty list of (B, 1, H, W) tensors, got {type(estimates).__name__}")
    check_tensor(target_name, target)
    check_shape(target_name, target, ("B", 1, "H", "W"))
    for index, estimate in enumerate(estimates):
        check_tensor(f"estimates[{index}]", estimate)
        check_same_device_dtype((target_name, target), (f"estimates[{index}]", estimate))
        if estimate.shape[0] != target.shape[0] or estimate.shape[-2:] != target.shape[-2:]:
            raise ValueError(
                f"estimates[{index}] must have the batch and image size of {target_name} "
                f"{tuple(target.shape)}, got {tuple(estimate.shape)}"
            )


def _reduce(per_pixel: torch.Tensor, reduction: str) -> torch.Tensor:
    if reduction == "mean":
        return per_pixel.mean()
    return per_pixel.flatten(1).sum(1).mean()


def edge_bce(
    prediction: torch.Tensor,
    target: torch.Tensor,
    from_logits: bool = False,
    balance: bool = False,
    reduction: str = "mean",
    eps: float = 1e-7,
) -> torch.Tensor:
    """Binary cross-entropy of an edge prediction against ground-truth edges (eq. 13).

    Args:
        prediction: ``(B, 1, H, W)`` probability, or logits with ``from_logits=True`` (stable
            where the probability saturates).
        target: ``(B, 1, H, W)`` ground truth in [0, 1], soft allowed.
        from_logits: whether ``prediction`` holds logits.
        balance: HED class balancing per image (module docstring).
        reduction: ``"mean"`` or ``"sum"`` (module docstring).
        eps: probabilities are clamped to ``[eps, 1 − eps]`` (probability input only).

    Returns:
        Scalar.

    Examples:
        >>> p, e = torch.tensor([0.9, 0.2]).view(1, 1, 1, 2), torch.tensor([1.0, 0.0]).view(1, 1, 1, 2)
        >>> round(edge_bce(p, e).item(), 4)  # -(log 0.9 + log 0.8) / 2
        0.1643
    """
    check_tensor("prediction", prediction)
    check_shape("prediction", prediction, ("B", 1, "H", "W"))
    check_tensor("target", target)
    check_shape("target", target, tuple(prediction.shape))
    check_same_device_dtype(("prediction", prediction), ("target", target))
    check_choice("reduction", reduction, REDUCTIONS)
    if from_logits:
        log_p = F.logsigmoid(prediction)
        log_q = F.logsigmoid(-prediction)
    else:
        clamped = prediction.clamp(eps, 1.0 - eps)
        log_p, log_q = clamped.log(), (1.0 - clamped).log()
    positive, negative = -target * log_p, -(1.0 - target) * log_q
    if balance:
        beta = 1.0 - target.mean(dim=(1, 2, 3), keepdim=True)
        positive, negative = beta * positive, (1.0 - beta) * negative
    return _reduce(positive + negative, reduction)


def tolerant_edge_bce(
    logits: torch.Tensor,
    target: torch.Tensor,
    tolerance: int,
    balance: bool = True,
    reduction: str = "mean",
) -> torch.Tensor:
    """Edge cross-entropy that forgives what the boundary benchmark forgives: offsets ≤ ``tolerance``.

    * a ground-truth edge pixel counts as found if the prediction is high *anywhere* within
      ``tolerance`` pixels: its positive term uses the largest logit of the ``(2t + 1)²`` window
      (the gradient goes to that pixel, so an edge one pixel off is pulled up, not punished);
    * pixels within ``tolerance`` of an edge, but not on it, are ignored: a sharp edge's response
      there is neither rewarded nor punished;
    * every other pixel is a negative: a blurred edge spreads its response beyond the band and is
      punished there, a sharp one is not.

    Widening the target instead (calling every band pixel an edge) would reward wide, i.e. blurred,
    responses. Soft targets (the annotators' mean) weight the positives; the band is the max filter
    of the target, and a pixel's negative weight is ``1 − band``. ``balance=True`` weights positives
    by the negatives' share of the total weight and negatives by the positives' (HED), per image.

    Args:
        logits: ``(B, 1, H, W)`` edge logits, e.g. :meth:`imuedge.CannyEdgeHead.logits`.
        target: ``(B, 1, H, W)`` ground truth in [0, 1].
        tolerance: pixels, ``≥ 1`` (0 is the plain :func:`edge_bce`).
        balance, reduction: as :func:`edge_bce`.

    Returns:
        Scalar.
    """
    check_tensor("logits", logits)
    check_shape("logits", logits, ("B", 1, "H", "W"))
    check_tensor("target", target)
    check_shape("target", target, tuple(logits.shape))
    check_int("tolerance", tolerance, 1)
    check_choice("reduction", reduction, REDUCTIONS)
    positive_weight, negative_weight = _tolerant_weights(target, tolerance, balance)
    return _tolerant_bce(logits, positive_weight, negative_weight, tolerance, reduction)


def _tolerant_weights(target: torch.Tensor, tolerance: int, balance: bool) -> tuple[torch.Tensor, torch.Tensor]:
    # Per-pixel weights of the positive and negative terms: they depend on the target only, so
    # EdgeLoss computes them once for all the stages it scores.
    band = F.max_pool2d(target, 2 * tolerance + 1, stride=1, padding=tolerance)
    positive_weight, negative_weight = target, 1.0 - band
    if balance:
        pos_total = positive_weight.sum(dim=(1, 2, 3), keepdim=True)
        neg_total = negative_weight.sum(dim=(1, 2, 3), keepdim=True)
        beta = neg_total / (pos_total + neg_total).clamp_min(1e-12)
        positive_weight, negative_weight = beta * positive_weight, (1.0 - beta) * negative_weight
    return positive_weight, negative_weight


def _tolerant_bce(
    logits: torch.Tensor, positive_weight: torch.Tensor, negative_weight: torch.Tensor, tolerance: int, reduction: str
) -> torch.Tensor:
    best_nearby = F.max_pool2d(logits, 2 * tolerance + 1, stride=1, padding=tolerance)
    per_pixel = -positive_weight * F.logsigmoid(best_nearby) - negative_weight * F.logsigmoid(-logits)
    return _reduce(per_pixel, reduction)


class ImageLoss(nn.Module):
    """Eq. (12): weighted squared error of every estimate to the sharp image.

    Args:
        mu: weight of the intermediate estimates (0.8).
        include_initial: weight ``f⁰`` by ``mu`` too (default 0, module docstring).
        reduction: ``"mean"`` (MSE) or ``"sum"`` (per-image sum of squares, eq. 12 literally).

    Shape:
        ``forward(estimates [(B, 1, H, W)] × (N + 1), sharp (B, 1, H, W))`` → scalar.

    Examples:
        >>> sharp = torch.zeros(1, 1, 2, 2)
        >>> round(ImageLoss()([sharp + 3, sharp + 1, sharp + 2], sharp).item(), 4)  # 0·9 + 0.8·1 + 1·4
        4.8
    """

    def __init__(self, mu: float = 0.8, include_initial: bool = False, reduction: str = "mean"):
        super().__init__()
        check_choice("reduction", reduction, REDUCTIONS)
        self.mu = check_number("mu", mu, inclusive=True)
        self.include_initial = bool(include_initial)
        self.reduction = reduction

    def forward(self, estimates: Sequence[torch.Tensor], sharp: torch.Tensor) -> torch.Tensor:
        _check_estimates(estimates, "sharp", sharp)
        weights = stage_weights(len(estimates), self.mu, "all", self.include_initial)
        total = sharp.new_zeros(())
        for weight, estimate in zip(weights, estimates, strict=True):
            if weight:
                total = total + weight * _reduce((estimate - sharp).square(), self.reduction)
        return total

    def extra_repr(self) -> str:
        return f"mu={self.mu}, include_initial={self.include_initial}, reduction={self.reduction!r}"


class EdgeLoss(nn.Module):
    """Edge cross-entropy of the estimates' predicted edges: ``"output"`` or ``"all"`` (eq. 14).

    Args:
        mode: ``"output"`` (final estimate only) or ``"all"`` (every stage, intermediate ones × ``mu``).
        head: edge predictor ``image → probability``; default :class:`imuedge.CannyEdgeHead`. A head
            with a ``logits(image)`` method (``CannyEdgeHead`` has one) is scored from its logits,
            which keeps the gradient where the probability saturates.
        mu: weight of the intermediate estimates (0.8).
        balance: HED class balancing.
        include_initial: weight ``f⁰`` by ``mu`` too (``"all"`` only).
        reduction: ``"mean"`` or ``"sum"``.
        tolerance: match edges within this many pixels, as the boundary benchmark does
            (:func:`tolerant_edge_bce`; needs a head with ``logits``). 0 is the plain cross-entropy
            of eq. (13).

    Shape:
        ``forward(estimates [(B, 1, H, W)] × (N + 1), edges (B, 1, H, W))`` → scalar.
    """

    def __init__(
        self,
        mode: str = "all",
        head: nn.Module | None = None,
        mu: float = 0.8,
        balance: bool = False,
        include_initial: bool = False,
        reduction: str = "mean",
        tolerance: int = 0,
    ):
        super().__init__()
        check_choice("mode", mode, EDGE_MODES)
        check_choice("reduction", reduction, REDUCTIONS)
        self.tolerance = check_int("tolerance", tolerance, 0)
        self.mode = mode
        self.head = CannyEdgeHead() if head is None else head
        self.mu = check_number("mu", mu, inclusive=True)
        self.balance = bool(balance)
        self.include_initial = bool(include_initial)
        self.reduction = reduction

    def forward(self, estimates: Sequence[torch.Tensor], edges: torch.Tensor) -> torch.Tensor:
        _check_estimates(estimates, "edges", edges)
        weights = stage_weights(len(estimates), self.mu, self.mode, self.include_initial)
        from_logits = callable(getattr(self.head, "logits", None))
        if self.tolerance:
            if not from_logits:
                raise TypeError(f"tolerance={self.tolerance} needs an edge head with a logits(image) method")
            positive_weight, negative_weight = _tolerant_weights(edges, self.tolerance, self.balance)
        total = edges.new_zeros(())
        for weight, estimate in zip(weights, estimates, strict=True):
            if weight:
                prediction = self.head.logits(estimate) if from_logits else self.head(estimate)
                if self.tolerance:
                    bce = _tolerant_bce(prediction, positive_weight, negative_weight, self.tolerance, self.reduction)
                else:
                    bce = edge_bce(prediction, edges, from_logits, self.balance, self.reduction)
                total = total + weight * bce
        return total

    def extra_repr(self) -> str:
        return (
            f"mode={self.mode!r}, mu={self.mu}, balance={self.balance}, reduction={self.reduction!r}, "
            f"tolerance={self.tolerance}"
        )


class DeblurLoss(nn.Module):
    """The training loss selected by name: ``"none"`` (eq. 12), ``"output"`` or ``"all"`` (eq. 14).

    ``"none"`` means no edge term, i.e. Nan & Ji's image loss; the edge modes replace it, as in the
    paper, unless ``image_weight > 0`` adds ``image_weight ×`` eq. (12) to them.

    Args:
        mode: one of :data:`LOSS_MODES`; an unknown name raises ``ValueError`` listing them.
        head, balance: of :class:`EdgeLoss` (edge modes).
        mu, include_initial, reduction: shared by both losses.
        image_weight: weight of eq. (12) added to an edge mode (0 in the paper).
        tolerance: of :class:`EdgeLoss` (edge modes).

    Shape:
        ``forward(estimates, sharp (B, 1, H, W), edges (B, 1, H, W) or None)`` → scalar; ``edges`` is
        needed by the edge modes only.

    Examples:
        >>> loss = DeblurLoss("all")
        >>> estimates = [torch.rand(2, 1, 16, 16) for _ in range(3)]
        >>> loss(estimates, torch.rand(2, 1, 16, 16), torch.zeros(2, 1, 16, 16)).shape
        torch.Size([])
    """

    def __init__(
        self,
        mode: str = "all",
        head: nn.Module | None = None,
        mu: float = 0.8,
        balance: bool = False,
        include_initial: bool = False,
        reduction: str = "mean",
        image_weight: float = 0.0,
        tolerance: int = 0,
    ):
        super().__init__()
        check_choice("mode", mode, LOSS_MODES)
        if isinstance(image_weight, bool) or not isinstance(image_weight, int | float) or image_weight < 0:
            raise ValueError(f"image_weight must be a number >= 0, got {image_weight!r}")
        self.mode = mode
        self.image_weight = float(image_weight)
        self.image_loss = ImageLoss(mu, include_initial, reduction)
        self.edge_loss = (
            None if mode == "none" else EdgeLoss(mode, head, mu, balance, include_initial, reduction, tolerance)
        )

    def forward(
        self, estimates: Sequence[torch.Tensor], sharp: torch.Tensor, edges: torch.Tensor | None = None
    ) -> torch.Tensor:
        if self.edge_loss is None:
            return self.image_loss(estimates, sharp)
        if edges is None:
            raise ValueError(f"edges must be given for mode={self.mode!r} (the ground-truth edges, (B, 1, H, W))")
        total = self.edge_loss(estimates, edges)
        if self.image_weight:
            total = total + self.image_weight * self.image_loss(estimates, sharp)
        return total

    def describe(self) -> str:
        """What the loss sums, in words (the training progress says it beside train/loss).

        Examples:
            >>> DeblurLoss("all", image_weight=1000.0, tolerance=2, balance=True).describe()
            'edge BCE of every stage (mu 0.8, balanced, 2-px tolerance) + 1000 x image loss (eq. 12)'
        """
        if self.edge_loss is None:
            return "image loss (eq. 12)"
        stages = "every stage" if self.mode == "all" else "the output"
        details = [f"mu {self.edge_loss.mu:g}"] if self.mode == "all" else []
        details += ["balanced"] if self.edge_loss.balance else []
        details += [f"{self.edge_loss.tolerance}-px tolerance"] if self.edge_loss.tolerance else []
        text = f"edge BCE of {stages}" + (f" ({', '.join(details)})" if details else "")
        return text + (f" + {self.image_weight:g} x image loss (eq. 12)" if self.image_weight else "")

    def extra_repr(self) -> str:
        return f"mode={self.mode!r}, image_weight={self.image_weight}"
