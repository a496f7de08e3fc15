"""Annotation studio: datasets of images / video frames, versioned masks, interop, agreement."""

from app.annotation.labels import TASKS, task_classes
from app.annotation.service import AnnotationService, Conflict, NotFound

__all__ = ["TASKS", "task_classes", "AnnotationService", "Conflict", "NotFound"]
