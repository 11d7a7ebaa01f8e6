"""Evaluation: reconstruction metrics (paper, PRBonn and surface protocols), mIoU and map
memory."""
