"""Evaluation: reconstruction metrics (paper and PRBonn protocols), mIoU and map memory."""
