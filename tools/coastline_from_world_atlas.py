#!/usr/bin/env python3
"""Convert Natural Earth 110m land (TopoJSON from the npm package world-atlas)
into the compact coastline file coastnav embeds (src/plot/coastline_110m.txt).

    npm pack world-atlas@2.0.2 && tar xzf world-atlas-2.0.2.tgz
    python3 tools/coastline_from_world_atlas.py package/land-110m.json > src/plot/coastline_110m.txt

Output: '#' header lines (provenance, licence), then one polyline a line,
"lon,lat lon,lat ..." in degrees with two decimals. The TopoJSON arcs are
delta-encoded quantized integers (TopoJSON specification, section 2.1.5):
position = cumulative sum * scale + translate. The polygons' cuts along the
antimeridian and the south pole are not coastline: polylines are split there,
and where they cross the antimeridian (a jump of more than 180 degrees in
longitude, which a map would draw as a line across the world).
"""
import json
import sys


def decode(arc, scale, translate):
    x = y = 0
    out = []
    for dx, dy in arc:
        x += dx
        y += dy
        out.append((x * scale[0] + translate[0], y * scale[1] + translate[1]))
    return out


def artificial(a, b):
    """A segment along the antimeridian or the pole (the polygon's cut, not a coast)."""
    on_edge = lambda p: abs(abs(p[0]) - 180.0) < 1e-6 or p[1] < -89.9
    return on_edge(a) and on_edge(b)


def split(points):
    run = [points[0]]
    for a, b in zip(points, points[1:]):
        if artificial(a, b) or abs(a[0] - b[0]) > 180.0:
            if len(run) > 1:
                yield run
            run = [b]
        else:
            run.append(b)
    if len(run) > 1:
        yield run


def main():
    topo = json.load(open(sys.argv[1]))
    t = topo["transform"]
    print("# Natural Earth 1:110m land boundaries (version 4.1.0), public domain")
    print("# (https://www.naturalearthdata.com/about/terms-of-use/: 'All versions of Natural Earth")
    print("# raster + vector map data found on this website are in the public domain').")
    print("# Taken from the npm package world-atlas 2.0.2 (land-110m.json, TopoJSON, ISC licence")
    print("# for the packaging) by tools/coastline_from_world_atlas.py.")
    print("# One polyline a line: lon,lat pairs in degrees, WGS84.")
    for arc in topo["arcs"]:
        for run in split(decode(arc, t["scale"], t["translate"])):
            print(" ".join(f"{lon:.2f},{lat:.2f}" for lon, lat in run))


if __name__ == "__main__":
    main()
