#!/usr/bin/env python3
"""Writes the broken-file corpus, crates/phyllo-cli/tests/broken/KIND/NAME (committed; the test
broken_files.rs runs the CLI on each). Files too large to commit (a 1 GiB line) are made by the
test itself. Run from the repository root: python3 scripts/make-broken.py"""
import os, struct, zlib

ROOT = "crates/phyllo-cli/tests/broken"

def put(kind, name, data):
    os.makedirs(f"{ROOT}/{kind}", exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(f"{ROOT}/{kind}/{name}", "wb") as f:
        f.write(data)

def chunk(t, body):
    return struct.pack(">I", len(body)) + t + body + struct.pack(">I", zlib.crc32(t + body) & 0xFFFFFFFF)

SIG = b"\x89PNG\r\n\x1a\n"

def png(w, h, rows, depth=8, color=0):
    ihdr = chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, depth, color, 0, 0, 0))
    return SIG + ihdr + chunk(b"IDAT", zlib.compress(rows, 9)) + chunk(b"IEND", b"")

def images():
    good = png(4, 3, b"".join(b"\x00" + bytes([x * 60 for x in range(4)]) for _ in range(3)))
    # Decompression bombs: a few hundred bytes declaring far more pixels than the limit
    # (2^28); the header is refused before any pixel buffer exists.
    put("image", "png-bomb-40000x40000.png", png(40000, 40000, b"\x00" * 40001 * 16))
    put("image", "png-bomb-rgb16-20000x20000.png", png(20000, 20000, b"\x00" * 120001 * 4, 16, 2))
    put("image", "png-zero-width.png", png(0, 5, b""))
    # Truncations at every chunk boundary of a good file, and inside each chunk.
    ends = [8, 8 + 25, 8 + 25 + 10, len(good) - 12]
    for k in ends:
        put("image", f"png-truncated-at-{k}.png", good[:k])
    put("image", "png-truncated-in-ihdr.png", good[:20])
    bad_crc = bytearray(good)
    bad_crc[8 + 4 + 4 + 13] ^= 0xFF  # the IHDR CRC
    put("image", "png-bad-crc.png", bytes(bad_crc))
    put("image", "png-bad-zlib.png", SIG + chunk(b"IHDR", struct.pack(">IIBBBBB", 4, 3, 8, 0, 0, 0, 0)) + chunk(b"IDAT", b"\x78\x9c\xff\xff\xff") + chunk(b"IEND", b""))
    put("image", "wrong-magic.png", "this is not a PNG file\n")
    put("image", "empty.png", b"")
    # JPEG: a frame header of 65535 x 65535, a truncated scan, a segment length past the end.
    sof = b"\xff\xc0" + struct.pack(">HBHHB", 11, 8, 65535, 65535, 1) + b"\x01\x11\x00"
    put("image", "jpeg-bomb-65535x65535.jpg", b"\xff\xd8" + sof + b"\xff\xd9")
    put("image", "jpeg-no-end-of-image.jpg", b"\xff\xd8\xff\xe0\x00\x10JFIF\x00\x01\x01\x00\x00\x01\x00\x01\x00\x00\xff\xda\x00\x08\x01\x01\x00\x00\x3f\x00\x12\x34")
    put("image", "jpeg-segment-past-end.jpg", b"\xff\xd8\xff\xe1\xff\xff\x00")
    put("image", "jpeg-only-soi.jpg", b"\xff\xd8\xff")
    # TIFF: 100000 x 100000, a tag count far past the file, an IFD outside the file, a strip
    # past the end.
    def ifd(entries, next_ifd=0):
        b = struct.pack("<H", len(entries))
        for tag, typ, count, value in entries:
            b += struct.pack("<HHII", tag, typ, count, value)
        return b + struct.pack("<I", next_ifd)
    big = [(256, 4, 1, 100000), (257, 4, 1, 100000), (258, 3, 1, 8), (259, 3, 1, 1), (262, 3, 1, 1), (273, 4, 1, 8), (277, 3, 1, 1), (278, 4, 1, 100000), (279, 4, 1, 16)]
    put("image", "tiff-bomb-100000x100000.tif", b"II*\x00" + struct.pack("<I", 8) + ifd(big))
    forged = [(256, 4, 1, 4), (257, 4, 1, 4), (273, 4, 0x3FFFFFFF, 8)]
    put("image", "tiff-forged-tag-count.tif", b"II*\x00" + struct.pack("<I", 8) + ifd(forged))
    put("image", "tiff-ifd-outside-file.tif", b"II*\x00" + struct.pack("<I", 0x7FFFFFF0))
    strip = [(256, 4, 1, 64), (257, 4, 1, 64), (258, 3, 1, 8), (259, 3, 1, 1), (262, 3, 1, 1), (273, 4, 1, 200), (277, 3, 1, 1), (278, 4, 1, 64), (279, 4, 1, 4096)]
    put("image", "tiff-strip-past-end.tif", b"II*\x00" + struct.pack("<I", 8) + ifd(strip) + b"\x00" * 40)
    # PGM and PFM.
    put("image", "pgm-bomb-99999x99999.pgm", b"P5\n99999 99999\n255\n" + b"\x00" * 64)
    put("image", "pgm-truncated-data.pgm", b"P5\n64 64\n255\n" + b"\x00" * 100)
    put("image", "pgm-maxval-zero.pgm", b"P5\n2 2\n0\n\x00\x00\x00\x00")
    put("image", "pgm-negative-width.pgm", b"P5\n-2 2\n255\n\x00\x00\x00\x00")
    put("image", "pgm-ascii-bad-sample.pgm", b"P2\n2 1\n255\n12 x\n")
    put("image", "pfm-nan-scale.pfm", b"Pf\n2 1\nnan\n" + b"\x00" * 8)
    put("image", "pfm-zero-scale.pfm", b"Pf\n2 1\n0\n" + b"\x00" * 8)
    put("image", "pfm-truncated.pfm", b"PF\n4 4\n-1\n" + b"\x00" * 20)
    put("image", "pfm-bomb-70000x70000.pfm", b"Pf\n70000 70000\n-1\n" + b"\x00" * 16)

def rigs():
    good = open("fuzz/corpus/rig_toml/stereo").read()
    put("rig", "nan-focal.toml", good.replace("fx_px = ", "fx_px = nan #", 1))
    put("rig", "inf-translation.toml", good.replace("translation_mm = [", "translation_mm = [inf, ", 1).replace("translation_mm = [inf, ", "translation_mm = [inf, 0.0, 0.0] # ", 1))
    put("rig", "missing-left.toml", 'format = "phyllo-rig"\nversion = 1\n')
    put("rig", "wrong-format.toml", good.replace('format = "', 'format = "x', 1))
    put("rig", "not-utf8.toml", good.encode()[:40] + b"\xff\xfe\xfd" + good.encode()[40:])
    put("rig", "deeply-nested.toml", "a = " + "[" * 20000 + "]" * 20000 + "\n")
    put("rig", "nan-matrix.yml", "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ nan, 0., 320., 0., 500., 240., 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n")
    put("rig", "mismatched-matrix.yml", "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\nM1: !!opencv-matrix\n   rows: 2\n   cols: 2\n   dt: d\n   data: [ 1., 0., 0., 1. ]\nD1: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n")
    put("rig", "deeply-nested.yml", "%YAML:1.0\n---\nM1: " + "[" * 100000 + "\n" + "".join(" " * min(k, 200) + "- x\n" for k in range(500)))
    put("rig", "deeply-nested.xml", '<?xml version="1.0"?>\n<opencv_storage>\n' + "<a>" * 10000 + "</a>" * 10000 + "\n</opencv_storage>\n")
    put("rig", "truncated.xml", '<?xml version="1.0"?>\n<opencv_storage>\n<M1 type_id="opencv-matrix">\n<rows>3</rows>')
    cal = open("data/middlebury2014_Q_Jadeplant/calib.txt").read()
    put("rig", "inf-baseline-calib.txt", cal.replace("baseline=380.135", "baseline=inf"))
    put("rig", "no-cam1-calib.txt", "\n".join(l for l in cal.splitlines() if not l.startswith("cam1")))

def scenes():
    good = open("examples/scenes/leaflet.toml").read()
    put("scene", "nan-position.toml", good.replace("position_mm = [0.0, 0.0, 0.0]", "position_mm = [nan, 0.0, 0.0]", 1))
    put("scene", "zero-baseline.toml", good.replace("baseline_mm = 130.0", "baseline_mm = 0.0"))
    put("scene", "deeply-nested.toml", "seed = " + "[" * 20000 + "]" * 20000 + "\n")
    put("scene", "unknown-key.toml", good + "\n[extra]\nvalue = 1\n")

def tables():
    patches = open("fuzz/corpus/csv_patches/demo").read()
    put("patches", "not-utf8.csv", patches.encode().replace(b"left.png", b"l\xffft.png", 1))
    put("patches", "short-row.csv", patches.splitlines()[0] + "\nleft.png,right.png,1\n")
    put("patches", "quote-left-open.csv", patches.splitlines()[0] + '\n"left.png,right.png,1\n')
    put("patches", "no-header.csv", "")
    put("patches", "nan-zenith-kept.csv", patches.splitlines()[0] + "\n" + "left.png,right.png,1,,10,10,NaN,inf,0,0.1,0.1,1.000,true,,1,2,3,4,5,0,0,1\n")
    put("groups", "empty-key.csv", "left,group\n,control\n")
    put("groups", "one-column.csv", "left\nl0.png\n")
    put("times", "nan-hours.csv", "left,hours\nleft.png,NaN\n")
    put("times", "not-utf8.csv", b"left,hours\nleft.png,\xff1\n")
    put("layout", "duplicate-well.csv", "plate,well,treatment,genotype,leaf,position\nP1,A1,c,g,1,base\nP1,A1,d,g,1,base\n")
    put("layout", "missing-column.csv", "plate,well,treatment\nP1,A1,c\n")
    put("layout", "not-utf8.csv", b"plate,well,treatment,genotype,leaf,position\nP1,A\xff1,c,g,1,base\n")
    put("captures", "nan-time.csv", "capture,time_h,plate,well,first,second\nc0,NaN,P1,A1,a.png,b.png\n")
    put("captures", "missing-column.csv", "capture,time_h,plate\nc0,0,P1\n")

def settings():
    put("leaf-settings", "unknown-key.toml", "no_such_key = 1\n")
    put("leaf-settings", "nan-value.toml", "[planes]\ninlier_mm = nan\n")
    put("leaf-settings", "not-utf8.toml", b"\xff\xfe = 1\n")
    put("leaf-settings", "deeply-nested.toml", "x = " + "{a = " * 20000 + "1" + "}" * 20000 + "\n")
    put("disc-settings", "unknown-key.toml", "no_such_key = 1\n")
    put("disc-settings", "wrong-type.toml", 'window = 35\n')
    put("roi", "nan-vertex.json", '[{"id": "a", "polygon": [[0, 0], [NaN, 1], [1, 1]]}]')
    put("roi", "two-vertices.json", '[{"id": "a", "polygon": [[0, 0], [1, 1]]}]')
    put("roi", "deeply-nested.json", "[" * 20000 + "]" * 20000)
    put("roi", "not-a-list.json", '{"id": "a"}')

images(); rigs(); scenes(); tables(); settings()
