#!/usr/bin/env python3
# Writes the seed corpora of the fuzz targets (tests/fuzz/corpus/<target>/): the shipped
# config and world files as they are, a few small hand-written variants, and binary seeds
# (map files of docs/map-format.md, CAN frames of DESIGN.md section 4) encoded here from the
# documented formats. Run it from anywhere; it rewrites the corpus folders it owns.
import os
import shutil
import struct
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
CORPUS = os.path.join(HERE, "corpus")


def target_dir(name):
    path = os.path.join(CORPUS, name)
    shutil.rmtree(path, ignore_errors=True)
    os.makedirs(path)
    return path


def write(folder, name, data):
    mode = "wb" if isinstance(data, bytes) else "w"
    with open(os.path.join(folder, name), mode) as f:
        f.write(data)


# --- config loader: TOML text -------------------------------------------------------------
d = target_dir("config_loader")
for name in ("scooterd.toml", "sim.toml", "hil.toml"):
    shutil.copy(os.path.join(ROOT, "config", name), os.path.join(d, name))
write(d, "empty.toml", "")
write(d, "one_key.toml", '[rt]\nperiod_ms = 25\n')
write(d, "misspelt_key.toml", '[rt]\nperoid_ms = 25\n')
write(d, "wrong_type.toml", '[rt]\npriority = "high"\n')
write(d, "out_of_range.toml", '[rt]\npriority = 1000\n')
write(d, "unknown_section.toml", '[rtt]\npriority = 10\n')
write(d, "syntax_error.toml", '[rt\npriority = = 10\n')
write(d, "inline_table.toml", 'rt = { priority = 10, cpu = 1 }\nlog.level = "debug"\n')

# --- world loader: TOML text --------------------------------------------------------------
d = target_dir("world_loader")
worlds = os.path.join(ROOT, "sim", "worlds")
for name in sorted(os.listdir(worlds)):
    if name.endswith(".toml"):
        shutil.copy(os.path.join(worlds, name), os.path.join(d, name))
write(d, "minimal.toml", '[robot]\nstart = [0.0, 0.0, 0.0]\n')
write(d, "box_and_move.toml",
      'name = "tiny"\n[[wall]]\nfrom = [0.0, 0.0]\nto = [4.0, 0.0]\ntexture = "stripes"\n'
      '[[box]]\ncenter = [2.0, 2.0]\nsize = [0.5, 0.5]\nyaw = 30.0\n'
      '[teach]\nroute = [[0.5, 1.0], [3.5, 1.0]]\npan = "forward"\n'
      '[repeat]\nlight = 0.5\n[[repeat.move]]\nbox = 0\noffset = [0.2, 0.0]\n')
write(d, "start_in_box.toml",
      '[[box]]\ncenter = [0.0, 0.0]\nsize = [1.0, 1.0]\n[robot]\nstart = [0.0, 0.0, 0.0]\n')
write(d, "bad_texture.toml",
      '[[wall]]\nfrom = [0.0, 0.0]\nto = [1.0, 0.0]\ntexture = "marble"\n'
      '[robot]\nstart = [0.5, 2.0, 90.0]\n')

# --- map loader: byte 0 = mode (odd: as is, even: header repaired), then a map file ---------


def map_file(points, viewpoints, path, version=1):
    payload = b"PNTS" + struct.pack("<I", len(points))
    for (x, y, cxx, cxy, cyy, n) in points:
        payload += struct.pack("<5dI", x, y, cxx, cxy, cyy, n)
    payload += b"VIEW" + struct.pack("<I", len(viewpoints))
    for (t, pose, pan, cov, seen) in viewpoints:
        payload += struct.pack("<q3dd6dI", t, *pose, pan, *cov, len(seen))
        payload += struct.pack("<%dI" % len(seen), *seen)
    payload += b"PATH" + struct.pack("<I", len(path))
    for (t, x, y, theta) in path:
        payload += struct.pack("<q3d", t, x, y, theta)
    head = b"SCOOTMAP" + struct.pack("<IIQI", version, 32, len(payload), zlib.crc32(payload))
    head += struct.pack("<I", zlib.crc32(head))
    return head + payload


points = [(1.0, 2.0, 0.01, 0.001, 0.02, 3), (4.5, -1.25, 0.04, 0.0, 0.04, 1),
          (-2.0, 0.5, 0.001, -0.0005, 0.003, 12)]
pose_cov = (0.01, 0.0, 0.001, 0.01, 0.0, 0.002)
viewpoints = [(1_000_000, (0.0, 0.0, 0.0), 0.3, pose_cov, [0, 1]),
              (51_000_000, (0.1, 0.0, 0.05), -0.2, (0.0,) * 6, [1, 2, 0])]
path = [(0, 0.0, 0.0, 0.0), (50_000_000, 0.025, 0.0, 0.01), (100_000_000, 0.05, 0.001, 0.02)]
good = map_file(points, viewpoints, path)
d = target_dir("map_loader")
write(d, "empty_map.bin", b"\x01" + map_file([], [], []))
write(d, "small_map.bin", b"\x01" + good)
write(d, "small_map_repaired.bin", b"\x00" + good)
write(d, "newer_version.bin", b"\x01" + map_file(points, [], [], version=2))
write(d, "truncated.bin", b"\x01" + good[:len(good) - 7])
write(d, "bad_index.bin", b"\x00" + map_file(points[:1], [(0, (0.0, 0.0, 0.0), 0.0, pose_cov, [5])], []))
write(d, "not_positive_definite.bin", b"\x00" + map_file([(0.0, 0.0, 1.0, 2.0, 1.0, 1)], [], []))

# --- CAN receiver: byte 0 = mode, then frames (see can_receiver_fuzz.cpp) -----------------


def crc8_j1850(data):
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def frame(can_id, body6, counter, flags=0):
    data = bytes(body6) + bytes([(flags & 0xF0) | (counter & 0x0F)])
    return data + bytes([crc8_j1850(data + bytes([can_id & 0xFF]))])


def record(can_id, data, dlc=8):
    return struct.pack("<IB", can_id, dlc) + data


def kernel_message(can_id, data, dlc=8):
    return bytes([16]) + struct.pack("<IBBBB", can_id, dlc, 0, 0, 0) + data


odometry = [frame(0x110, struct.pack("<ih", 1000 * i, -250), i, 0x20) for i in range(4)]
head = [frame(0x111, struct.pack("<hhBB", 1500, -300, 1, 0), i) for i in range(3)]
drive = frame(0x210, struct.pack("<hhBB", 500, 1200, 1, 0), 0)
head_command = frame(0x211, struct.pack("<hHBB", -4500, 9000, 0, 0), 0)
heartbeat = frame(0x700, bytes([3, 0x04]) + struct.pack("<H", 7) + bytes(2), 0)
d = target_dir("can_receiver")
write(d, "valid_frames.bin",
      b"\x00" + b"".join(record(0x110, f) for f in odometry) +
      b"".join(record(0x111, f) for f in head) + record(0x210, drive) +
      record(0x211, head_command) + record(0x700, heartbeat))
write(d, "rejections.bin",
      b"\x00" + record(0x110, odometry[0]) + record(0x110, odometry[0]) +  # repeated counter
      record(0x110, odometry[2]) +                                        # skipped: loss
      record(0x111, head[0][:7] + bytes([head[0][7] ^ 0x5A])) +           # bad CRC
      record(0x211, head_command, dlc=6) + record(0x123, drive) +         # DLC, unknown ID
      record(0x700, heartbeat[:0] + bytes([9]) + heartbeat[1:]))          # bad mode (CRC too)
write(d, "repaired_protocol_ids.bin",
      b"\x06" + b"".join(record(i, bytes([i * 17 % 256] * 8), dlc=8) for i in range(10)))
write(d, "kernel_messages.bin",
      b"\x01" + b"".join(kernel_message(0x110, f) for f in odometry) +
      kernel_message(0x700, heartbeat) +
      bytes([15]) + bytes(15) +                                            # short message
      kernel_message(0x110 | 0x80000000, odometry[0]) +                    # extended frame
      kernel_message(0x111, head[0], dlc=9))                               # len over 8
# --- control socket: one request line each (docs/operating.md, "The protocol") ------------
d = target_dir("control_request")
CONTROL_REQUESTS = {
    "status.json": '{"id":1,"cmd":"status"}',
    "stats.json": '{"cmd":"stats"}',
    "watch.json": '{"id":2,"cmd":"watch"}',
    "teach_start.json": '{"id":3,"cmd":"teach","action":"start"}',
    "teach_stop.json": '{"cmd":"teach","action":"stop"}',
    "map_save.json": '{"id":4,"cmd":"map","action":"save","path":"lab.map"}',
    "map_load_absolute.json": '{"cmd":"map","action":"load","path":"/var/lib/scooterd/maps/lab.map"}',
    "map_load_escape.json": '{"cmd":"map","action":"load","path":"maps/../../../etc/passwd"}',
    "map_bad_action.json": '{"cmd":"map","action":"sav","path":"x"}',
    "record_start.json": '{"id":9,"cmd":"record","action":"start","dir":"run1"}',
    "record_stop.json": '{"cmd":"record","action":"stop"}',
    "record_start_escape.json": '{"cmd":"record","action":"start","dir":"runs/../../../etc"}',
    "record_start_no_dir.json": '{"cmd":"record","action":"start"}',
    "record_stop_with_dir.json": '{"cmd":"record","action":"stop","dir":"run1"}',
    "goto.json": '{"id":5,"cmd":"goto","x":3.0,"y":1.5,"heading_deg":90}',
    "goto_negative.json": '{"cmd":"goto","x":-2.5,"y":-1e-3}',
    "goto_out_of_range.json": '{"cmd":"goto","x":1e300,"y":0}',
    "teleop.json": '{"id":6,"cmd":"teleop","speed":0.3,"steering_deg":10,"timeout_ms":150}',
    "teleop_too_fast.json": '{"cmd":"teleop","speed":9.0}',
    "repeat.json": '{"cmd":"repeat"}',
    "stop.json": '{"id":18446744073709551615,"cmd":"stop"}',
    "reset_with_argument.json": '{"cmd":"reset","force":true}',
    "relocalize.json": '{"id":4,"cmd":"relocalize"}',
    "relocalize_with_argument.json": '{"cmd":"relocalize","x":1.0}',
    "unknown_command.json": '{"id":7,"cmd":"stauts"}',
    "unknown_argument.json": '{"cmd":"goto","x":1,"y":2,"headng_deg":3}',
    "missing_cmd.json": '{"id":8}',
    "negative_id.json": '{"id":-1,"cmd":"status"}',
    "not_an_object.json": '[1,2,{"cmd":"status"}]',
    "nested.json": '{"cmd":[[[[{"a":[[]]}]]]]}',
    "malformed.json": '{"cmd":"status"',
    "huge_number.json": '{"cmd":"goto","x":1e400,"y":0}',
    "unicode.json": '{"cmd":"map","action":"save","path":"\\u00e9t\\u00e9/\\ud83d\\ude00.map"}',
    "nul_in_path.json": '{"cmd":"map","action":"load","path":"a\\u0000b"}',
    "crlf.json": '{"cmd":"status"}\r',
}
for name, line in CONTROL_REQUESTS.items():
    write(d, name, line)
write(d, "invalid_utf8.json", b'{"cmd":"map","action":"save","path":"\xff\xfe.map"}')

# --- libFuzzer dictionaries of the TOML targets: syntax and the key names of the seeds ----
TOML_SYNTAX = ["[", "]", "[[", "]]", "=", "\"", "'", "\"\"\"", ",", "{", "}", ".", "#", "\n",
               "true", "false", "nan", "inf", "-inf", "+inf", "0x", "1e308", "-0.0",
               "1979-05-27T07:32:00Z", "9223372036854775807", "-9223372036854775808"]


def write_dict(target):
    words = set(TOML_SYNTAX)
    folder = os.path.join(CORPUS, target)
    for name in os.listdir(folder):
        for line in open(os.path.join(folder, name), encoding="utf-8"):
            line = line.strip()
            if line.startswith("["):
                words.add(line.split("#")[0].strip())
            elif "=" in line and not line.startswith("#"):
                words.add(line.split("=")[0].strip())
    os.makedirs(os.path.join(HERE, "dict"), exist_ok=True)
    with open(os.path.join(HERE, "dict", target + ".dict"), "w") as f:
        f.write("# libFuzzer dictionary of %s, written by make_seeds.py\n" % target)
        for word in sorted(words):
            escaped = word.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\x0A")
            f.write('"%s"\n' % escaped)


write_dict("config_loader")
write_dict("world_loader")

# The control requests' dictionary: JSON syntax, the command and argument names and values.
CONTROL_WORDS = ['{', '}', '[', ']', ':', ',', '"', '\\', '\\u0000', '\\ud800', 'true', 'false',
                 'null', '-0', '1e308', '-1e308', '18446744073709551616', '"id"', '"cmd"',
                 '"status"', '"stats"', '"watch"', '"teach"', '"map"', '"goto"', '"repeat"',
                 '"stop"', '"reset"', '"teleop"', '"relocalize"', '"record"', '"dir"', '"action"',
                 '"start"', '"save"', '"load"',
                 '"path"', '"x"', '"y"', '"heading_deg"', '"speed"', '"steering_deg"',
                 '"timeout_ms"', '..', '/', '/var/lib/scooterd/', '\n']
with open(os.path.join(HERE, "dict", "control_request.dict"), "w") as f:
    f.write("# libFuzzer dictionary of control_request, written by make_seeds.py\n")
    for word in CONTROL_WORDS:
        escaped = word.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\x0A")
        f.write('"%s"\n' % escaped)
print("seed corpora written to", CORPUS)
