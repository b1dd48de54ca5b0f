"""Preparation: segmentation → surface, cutting at the MV and PV ostia, landmarks, orientation."""
