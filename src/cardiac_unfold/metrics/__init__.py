"""Measures of how faithful a map is: distortion, geodesic vs 2D distance, regions, lesion rings."""
