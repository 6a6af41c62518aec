"""Write an OpenStreetMap extract (.osm) of the car roads of an OSM-derived SUMO network inside a box."""
import math, sys
import xml.sax.saxutils as su
import sumolib

A, F, K0 = 6378137.0, 1 / 298.257223563, 0.9996
E2 = F * (2 - F)
EP2 = E2 / (1 - E2)


def utm_to_lonlat(x, y, zone):
    """Inverse transverse Mercator (Snyder 1987, eq. 8-18 to 8-25), WGS84, northern hemisphere."""
    x = x - 500000.0
    m = y / K0
    mu = m / (A * (1 - E2 / 4 - 3 * E2 ** 2 / 64 - 5 * E2 ** 3 / 256))
    e1 = (1 - math.sqrt(1 - E2)) / (1 + math.sqrt(1 - E2))
    p1 = (mu + (3 * e1 / 2 - 27 * e1 ** 3 / 32) * math.sin(2 * mu) + (21 * e1 ** 2 / 16 - 55 * e1 ** 4 / 32)
          * math.sin(4 * mu) + 151 * e1 ** 3 / 96 * math.sin(6 * mu) + 1097 * e1 ** 4 / 512 * math.sin(8 * mu))
    c1, t1 = EP2 * math.cos(p1) ** 2, math.tan(p1) ** 2
    n1 = A / math.sqrt(1 - E2 * math.sin(p1) ** 2)
    r1 = A * (1 - E2) / (1 - E2 * math.sin(p1) ** 2) ** 1.5
    d = x / (n1 * K0)
    lat = p1 - n1 * math.tan(p1) / r1 * (d ** 2 / 2 - (5 + 3 * t1 + 10 * c1 - 4 * c1 ** 2 - 9 * EP2) * d ** 4 / 24
                                          + (61 + 90 * t1 + 298 * c1 + 45 * t1 ** 2 - 252 * EP2 - 3 * c1 ** 2) * d ** 6 / 720)
    lon = (d - (1 + 2 * t1 + c1) * d ** 3 / 6 + (5 - 2 * c1 + 28 * t1 - 3 * c1 ** 2 + 8 * EP2 + 24 * t1 ** 2) * d ** 5 / 120) / math.cos(p1)
    return math.degrees(lon) + (zone - 1) * 6 - 180 + 3, math.degrees(lat)


CAR = ("primary", "secondary", "tertiary", "unclassified", "residential", "living_street", "primary_link",
       "secondary_link", "tertiary_link", "trunk", "motorway", "motorway_link", "trunk_link")


def main(net_file, box, out, source):
    x0, y0, x1, y1 = box
    net = sumolib.net.readNet(net_file, withInternal=False)
    off = net.getLocationOffset()
    zone = int(net._location["projParameter"].split("+zone=")[1].split()[0])
    ll = lambda p: utm_to_lonlat(p[0] - off[0], p[1] - off[1], zone)  # noqa: E731
    inside = lambda p: x0 <= p[0] <= x1 and y0 <= p[1] <= y1  # noqa: E731
    nodes, ways, done = {}, [], set()
    nid = [9_000_000_000]

    def node(p, key=None):
        if key is not None and key in nodes:
            return nodes[key][0]
        nid[0] += 1
        nodes[key if key is not None else ("p", nid[0])] = (nid[0], ll(p))
        return nid[0]

    for e in sorted(net.getEdges(), key=lambda e: e.getID()):
        t = e.getType().split(".", 1)[-1]
        if not e.getType().startswith("highway.") or t not in CAR or e.getID() in done:
            continue
        shape = e.getShape()
        if not all(inside(p) for p in shape):
            continue
        rev = net.getEdge("-" + e.getID()) if net.hasEdge("-" + e.getID()) else (
            net.getEdge(e.getID()[1:]) if e.getID().startswith("-") and net.hasEdge(e.getID()[1:]) else None)
        done.add(e.getID())
        if rev is not None:
            done.add(rev.getID())
        fn, tn = e.getFromNode(), e.getToNode()
        refs = [node(fn.getCoord(), ("j", fn.getID()))]
        refs += [node(p) for p in shape[1:-1]]
        refs.append(node(tn.getCoord(), ("j", tn.getID())))
        lanes = sum(1 for ln in e.getLanes() if ln.allows("passenger"))
        tags = {"highway": t, "maxspeed": str(int(round(e.getSpeed() * 3.6))), "lanes": str(max(lanes, 1)),
                "oneway": "no" if rev is not None else "yes"}
        if rev is not None:
            tags["lanes"] = str(max(lanes, 1) + sum(1 for ln in rev.getLanes() if ln.allows("passenger")))
        if e.getName():
            tags["name"] = e.getName()
        ways.append((e.getID().lstrip("-").split("#")[0], refs, tags))
    lons = [v[1][0] for v in nodes.values()]
    lats = [v[1][1] for v in nodes.values()]
    with open(out, "w") as fh:
        fh.write('<?xml version="1.0" encoding="UTF-8"?>\n')
        fh.write(f'<!-- {su.escape(source)} -->\n')
        fh.write('<osm version="0.6" generator="lateral-study net2osm" copyright="OpenStreetMap and contributors" '
                 'attribution="http://www.openstreetmap.org/copyright" '
                 'license="http://opendatacommons.org/licenses/odbl/1-0/">\n')
        fh.write(f' <bounds minlat="{min(lats):.7f}" minlon="{min(lons):.7f}" maxlat="{max(lats):.7f}" '
                 f'maxlon="{max(lons):.7f}"/>\n')
        for i, (lon, lat) in sorted(nodes.values()):
            fh.write(f' <node id="{i}" version="1" lat="{lat:.7f}" lon="{lon:.7f}"/>\n')
        for k, (wid, refs, tags) in enumerate(ways):
            fh.write(f' <way id="{8_000_000_000 + k}" version="1">\n')
            for r in refs:
                fh.write(f'  <nd ref="{r}"/>\n')
            for kk, vv in sorted(tags.items()):
                fh.write(f'  <tag k="{kk}" v="{su.escape(vv, {chr(34): "&quot;"})}"/>\n')
            fh.write(f'  <tag k="source:osm_way" v="{wid}"/>\n')
            fh.write(' </way>\n')
        fh.write('</osm>\n')
    print(f"{len(nodes)} nodes, {len(ways)} ways -> {out}")


if __name__ == "__main__":
    main(sys.argv[1], tuple(float(v) for v in sys.argv[2].split(",")), sys.argv[3], sys.argv[4])
