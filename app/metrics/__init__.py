"""Standard performance metrics of the dissertation's Appendix (Islam 2021).

* :mod:`.image_quality` -- PSNR, SSIM, the authors' paired PSNR(L)/SSIM(RGB) convention
* :mod:`.uiqm` -- UIQM = 0.0282 UICM + 0.2953 UISM + 3.5753 UIConM (FUnIE-GAN ``uqim_utils.py``)
* :mod:`.saliency` -- SOD: MAE, PR curve, F_beta^max, S-measure
* :mod:`.segmentation` -- per-class F (Dice), IoU, mIoU, SUIM colour codes
* :mod:`.detection` -- box IoU, VOC AP / mAP
* :mod:`.folders` -- folder-level enhancement and saliency evaluation
"""

from .detection import average_precision, iou_matrix, iou_xywh, mean_average_precision
from .folders import evaluate_enhancement, evaluate_saliency
from .image_quality import mse, paired_quality, psnr, resize_image, rgb_to_luma, ssim
from .saliency import evaluate_saliency_maps, fbeta_curve, fbeta_from_pr, fbeta_max, mae, pr_curve, s_measure
from .segmentation import (
    SUIM_CLASSES,
    SUIM_CODES,
    SuimClass,
    confusion_matrix,
    mean_iou,
    per_class_f_score,
    per_class_iou,
    rgb_to_suim,
    scores_from_confusion,
    segmentation_scores,
    suim_to_rgb,
)
from .uiqm import UIQM_COEFFS, alpha_trimmed_mean, uicm, uiconm, uiqm, uism

__all__ = [
    "mse",
    "psnr",
    "ssim",
    "rgb_to_luma",
    "resize_image",
    "paired_quality",
    "UIQM_COEFFS",
    "alpha_trimmed_mean",
    "uicm",
    "uism",
    "uiconm",
    "uiqm",
    "mae",
    "pr_curve",
    "fbeta_curve",
    "fbeta_from_pr",
    "fbeta_max",
    "s_measure",
    "evaluate_saliency_maps",
    "SUIM_CLASSES",
    "SUIM_CODES",
    "SuimClass",
    "rgb_to_suim",
    "suim_to_rgb",
    "confusion_matrix",
    "per_class_f_score",
    "per_class_iou",
    "mean_iou",
    "scores_from_confusion",
    "segmentation_scores",
    "iou_xywh",
    "iou_matrix",
    "average_precision",
    "mean_average_precision",
    "evaluate_enhancement",
    "evaluate_saliency",
]
