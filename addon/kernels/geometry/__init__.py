"""Triangles and the rays that meet them: the BVH layouts our traversal reads and the operations on them
(bvh.py), where trees come from (Warp's builders read back, warp_bvh.py; our own binned SAH, sah.py; which one
a mesh gets, build.py), the watertight triangle test (triangle.py), the traversals (traversal.py), what a hit
gives the integrator (hits.py), robust offsets of the next ray's origin (offset.py), the boxes of point arrays
(bounds.py), and the geometry on a device (device_geometry.py, upload.py), kept between renders for Persistent
Data (persistent.py)."""
