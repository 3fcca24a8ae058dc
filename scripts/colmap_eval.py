#!/usr/bin/python3
"""Helpers + evaluator for the COLMAP relocalization baseline (scripts/colmap_baseline.sh).

Plain python (no numpy). Subcommands:
  lists        write train/test image-name lists for a split
  known-model  write a COLMAP text model (cameras/images/points3D) from GT training poses
  pose-pairs   pair list: each image of --from with its k nearest --to images by GT pose
  retr-prep    build a retrieval database (copy of the main DB + fake matches + rank log)
  retr-read    top-N training images per query from the vocab_tree_matcher rank log
  check-map    check that the training poses in a model equal the GT-derived ones
  eval         evaluate registered test poses against ground truth
Poses: frame-XXXXXX.pose.txt = 4x4 world_from_camera (camera-to-world), row-major, metres.
"""
import argparse
import json
import math
import os
import sqlite3
import sys

MAX_IMAGE_ID = 2147483647  # COLMAP kMaxNumImages (pair_id = id1 * MAX + id2, id1 < id2)


# ----------------------------------------------------------------------------- math
def mat_t(a):
    return [[a[j][i] for j in range(3)] for i in range(3)]


def mat_mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def mat_vec(a, v):
    return [sum(a[i][k] * v[k] for k in range(3)) for i in range(3)]


def mat_inv(m):
    a, b, c = m[0]
    d, e, f = m[1]
    g, h, i = m[2]
    co = [[e * i - f * h, -(d * i - f * g), d * h - e * g],
          [-(b * i - c * h), a * i - c * g, -(a * h - b * g)],
          [b * f - c * e, -(a * f - c * d), a * e - b * d]]
    det = a * co[0][0] + b * co[0][1] + c * co[0][2]
    return [[co[j][k] / det for j in range(3)] for k in range(3)]


def orthonormalize(r):
    """Nearest rotation (polar decomposition by Newton iteration R <- (R + R^-T) / 2).
    The 7-Scenes GT rotations are slightly scaled (R^T R ~ (1 - 1e-4) I), which alone would give
    ~0.5-1 deg of 'error' through acos((tr - 1) / 2)."""
    for _ in range(20):
        it = mat_t(mat_inv(r))
        r = [[0.5 * (r[i][j] + it[i][j]) for j in range(3)] for i in range(3)]
    return r


def rot_angle_deg(r):
    c = (r[0][0] + r[1][1] + r[2][2] - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def rot_to_quat(r):
    """Rotation matrix -> (w, x, y, z), w >= 0."""
    tr = r[0][0] + r[1][1] + r[2][2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x, y, z = 0.25 * s, (r[2][1] - r[1][2]) / s, (r[0][2] - r[2][0]) / s, (r[1][0] - r[0][1]) / s
    elif r[0][0] > r[1][1] and r[0][0] > r[2][2]:
        s = math.sqrt(1.0 + r[0][0] - r[1][1] - r[2][2]) * 2
        w, x, y, z = (r[2][1] - r[1][2]) / s, 0.25 * s, (r[0][1] + r[1][0]) / s, (r[0][2] + r[2][0]) / s
    elif r[1][1] > r[2][2]:
        s = math.sqrt(1.0 + r[1][1] - r[0][0] - r[2][2]) * 2
        w, x, y, z = (r[0][2] - r[2][0]) / s, (r[0][1] + r[1][0]) / s, 0.25 * s, (r[1][2] + r[2][1]) / s
    else:
        s = math.sqrt(1.0 + r[2][2] - r[0][0] - r[1][1]) * 2
        w, x, y, z = (r[1][0] - r[0][1]) / s, (r[0][2] + r[2][0]) / s, (r[1][2] + r[2][1]) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    q = [w / n, x / n, y / n, z / n]
    if q[0] < 0:
        q = [-v for v in q]
    return q


def quat_to_rot(q):
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]


# ----------------------------------------------------------------------------- data
def stem_of(name):
    return name.split('.')[0]  # frame-000123.color.jpg -> frame-000123


def read_split(path):
    with open(path) as f:
        return [l.strip() for l in f if l.strip() and not l.startswith('#')]


def load_gt(data, stem):
    """Returns (R_wc, c) : world_from_camera rotation and camera centre."""
    with open(os.path.join(data, stem + '.pose.txt')) as f:
        rows = [[float(v) for v in l.split()] for l in f if l.strip()]
    r = orthonormalize([rows[i][:3] for i in range(3)])
    c = [rows[i][3] for i in range(3)]
    return r, c


def gt_cw(data, stem):
    """world-to-camera (R_cw, t_cw) from the GT camera-to-world pose."""
    r_wc, c = load_gt(data, stem)
    r_cw = mat_t(r_wc)
    t_cw = [-v for v in mat_vec(r_cw, c)]
    return r_cw, t_cw


def read_images_txt(path):
    """name -> (R_cw, t_cw, image_id) from a COLMAP images.txt."""
    out = {}
    with open(path) as f:
        lines = [l for l in f if not l.startswith('#')]
    # each image occupies two lines (the second may be empty)
    i = 0
    while i < len(lines):
        l = lines[i].split()
        if not l:
            i += 1
            continue
        image_id = int(l[0])
        q = [float(v) for v in l[1:5]]
        t = [float(v) for v in l[5:8]]
        name = l[9]
        out[name] = (quat_to_rot(q), t, image_id)
        i += 2
    return out


def db_images(db):
    con = sqlite3.connect(db)
    rows = con.execute('SELECT image_id, name, camera_id FROM images').fetchall()
    con.close()
    return rows


# ----------------------------------------------------------------------------- commands
def cmd_lists(a):
    train = read_split(os.path.join(a.data, a.train_split))
    test = read_split(os.path.join(a.data, a.test_split))
    assert not set(train) & set(test), 'train/test overlap'
    os.makedirs(a.out, exist_ok=True)
    for fn, stems in (('train_list.txt', train), ('test_list.txt', test)):
        with open(os.path.join(a.out, fn), 'w') as f:
            for s in stems:
                f.write(s + '.color.jpg\n')
    print('train %d test %d' % (len(train), len(test)))


def cmd_known_model(a):
    names = set(read_split(a.train_list))
    rows = db_images(a.db)
    cams = sorted({cid for (_, n, cid) in rows if n in names})
    assert len(cams) == 1, 'expected one shared camera, got %s' % cams
    con = sqlite3.connect(a.db)
    cam = con.execute('SELECT camera_id, model, width, height FROM cameras WHERE camera_id=?',
                      (cams[0],)).fetchone()
    con.close()
    assert cam[1] == 1, 'camera model must be PINHOLE (1), got %d' % cam[1]
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, 'cameras.txt'), 'w') as f:
        f.write('%d PINHOLE %d %d %s\n' % (cam[0], cam[2], cam[3], a.params.replace(',', ' ')))
    n = 0
    with open(os.path.join(a.out, 'images.txt'), 'w') as f:
        for image_id, name, cid in sorted(rows):
            if name not in names:
                continue
            r_cw, t_cw = gt_cw(a.data, stem_of(name))
            q = rot_to_quat(r_cw)
            f.write('%d %.12f %.12f %.12f %.12f %.12f %.12f %.12f %d %s\n\n' %
                    (image_id, q[0], q[1], q[2], q[3], t_cw[0], t_cw[1], t_cw[2], cid, name))
            n += 1
    open(os.path.join(a.out, 'points3D.txt'), 'w').close()
    assert n == len(names), 'some training images missing in db (%d/%d)' % (n, len(names))
    print('known model: camera %d, %d images' % (cam[0], n))


def pose_score(pa, pb, deg_per_m):
    (ra, ca), (rb, cb) = pa, pb
    d = math.sqrt(sum((x - y) ** 2 for x, y in zip(ca, cb)))
    # viewing direction = camera z axis in world = third column of R_wc
    za = [ra[i][2] for i in range(3)]
    zb = [rb[i][2] for i in range(3)]
    ang = math.degrees(math.acos(max(-1.0, min(1.0, sum(x * y for x, y in zip(za, zb))))))
    return d + ang / deg_per_m


def cmd_pose_pairs(a):
    src = read_split(a.frm)
    dst = read_split(a.to)
    poses = {n: load_gt(a.data, stem_of(n)) for n in set(src) | set(dst)}
    pairs, seen = [], set()
    for s in src:
        cand = sorted((pose_score(poses[s], poses[d], a.deg_per_m), d) for d in dst if d != s)
        for _, d in cand[:a.k]:
            key = tuple(sorted((s, d)))
            if key in seen:
                continue
            seen.add(key)
            pairs.append((s, d))
    with open(a.out, 'w') as f:
        for s, d in pairs:
            f.write('%s %s\n' % (s, d))
    print('%d unique pairs (%d images x k=%d)' % (len(pairs), len(src), a.k))


def cmd_retr_prep(a):
    """Retrieval DB = copy of the main DB (all images), matches cleared. Every pair (query,
    other image) gets an EMPTY `matches` row and no two_view_geometry row: vocab_tree_matcher
    then skips descriptor matching and only 'verifies' the empty match set of each pair it
    retrieved, inserting a two_view_geometries row for exactly those pairs. A trigger logs the
    insertion order; with one matcher/verifier thread this is the retrieval rank order."""
    import shutil
    shutil.copyfile(a.db, a.out)
    queries = read_split(a.queries)
    con = sqlite3.connect(a.out)
    con.execute('DELETE FROM matches')
    con.execute('DELETE FROM two_view_geometries')
    con.execute('DROP TABLE IF EXISTS retr_log')
    con.execute('CREATE TABLE retr_log (seq INTEGER PRIMARY KEY AUTOINCREMENT, pair_id INTEGER)')
    con.execute('CREATE TRIGGER retr_log_trg AFTER INSERT ON two_view_geometries '
                'BEGIN INSERT INTO retr_log (pair_id) VALUES (NEW.pair_id); END')
    ids = dict((n, i) for (i, n) in con.execute('SELECT image_id, name FROM images'))
    assert all(q in ids for q in queries)
    rows = set()
    for q in queries:
        for n, i in ids.items():
            if n == q:
                continue
            a1, a2 = sorted((ids[q], i))
            rows.add(a1 * MAX_IMAGE_ID + a2)
    con.executemany('INSERT INTO matches (pair_id, rows, cols, data) VALUES (?, 0, 2, ?)',
                    [(p, b'') for p in rows])
    con.commit()
    con.close()
    print('retrieval db: %d images, %d queries, %d fake match rows' % (len(ids), len(queries),
                                                                       len(rows)))


def cmd_retr_read(a):
    """Write '<query> <train>' for the first --num TRAINING images of each query's ranked
    retrieval list (other query images in the list are skipped)."""
    queries = read_split(a.queries)
    qset = set(queries)
    con = sqlite3.connect(a.rdb)
    names = dict(con.execute('SELECT image_id, name FROM images'))
    ranked = {q: [] for q in queries}
    for (pid,) in con.execute('SELECT pair_id FROM retr_log ORDER BY seq'):
        n1, n2 = names[pid // MAX_IMAGE_ID], names[pid % MAX_IMAGE_ID]
        # a (query, query) pair is logged once, under whichever query came first: ignore
        if n1 in qset and n2 not in qset:
            ranked[n1].append(n2)
        elif n2 in qset and n1 not in qset:
            ranked[n2].append(n1)
    con.close()
    short, skipped = 0, []
    with open(a.pairs, 'w') as f:
        for q in queries:
            top = ranked[q][:a.num]
            if len(top) < a.num:
                short += 1
                print('WARNING: %s: only %d training images retrieved' % (q, len(top)),
                      file=sys.stderr)
            for o in top:
                f.write('%s %s\n' % (q, o))
    print('retrieval: %d queries, %d with < %d training images' % (len(queries), short, a.num))


def cmd_check_map(a):
    names = read_split(a.train_list)
    imgs = read_images_txt(os.path.join(a.model, 'images.txt'))
    max_dt, max_dr, missing = 0.0, 0.0, 0
    for n in names:
        if n not in imgs:
            missing += 1
            continue
        r, t, _ = imgs[n]
        r_gt, t_gt = gt_cw(a.data, stem_of(n))
        max_dt = max(max_dt, math.sqrt(sum((x - y) ** 2 for x, y in zip(t, t_gt))))
        max_dr = max(max_dr, rot_angle_deg(mat_mul(mat_t(r), r_gt)))
    res = {'train_missing': missing, 'train_max_dt_m': max_dt, 'train_max_drot_deg': max_dr}
    print(json.dumps(res))
    if a.json:
        with open(a.json, 'w') as f:
            json.dump(res, f, indent=1)
    if missing or max_dt > 1e-6 or max_dr > 1e-4:
        print('ERROR: training poses moved or missing', file=sys.stderr)
        sys.exit(1)


def median(v):
    s = sorted(v)
    n = len(s)
    if n == 0:
        return float('nan')
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


def cmd_eval(a):
    tests = read_split(a.test_list)
    imgs = read_images_txt(os.path.join(a.model, 'images.txt'))
    inf = float('inf')
    per = []
    for n in tests:
        r_gt_wc, c_gt = load_gt(a.data, stem_of(n))
        if n not in imgs:
            per.append((n, inf, inf, False))
            continue
        r_cw, t_cw, _ = imgs[n]
        r_wc = mat_t(r_cw)
        c = [-v for v in mat_vec(r_wc, t_cw)]
        dt = 100.0 * math.sqrt(sum((x - y) ** 2 for x, y in zip(c, c_gt)))
        # angle of R_est^T R_gt (camera-to-world rotations)
        dr = rot_angle_deg(mat_mul(mat_t(r_wc), r_gt_wc))
        per.append((n, dt, dr, True))
    N = len(per)

    def pct(tc, td):
        return 100.0 * sum(1 for (_, t, r, _) in per if t <= tc and r <= td) / N

    reg = [p for p in per if p[3]]
    res = {
        'num_test': N,
        'registered': len(reg),
        'unregistered': N - len(reg),
        'pct_5cm_5deg': pct(5, 5),
        'pct_2cm_2deg': pct(2, 2),
        'pct_10cm_10deg': pct(10, 10),
        'median_cm': median([p[1] for p in per]),
        'median_deg': median([p[2] for p in per]),
        'median_cm_registered': median([p[1] for p in reg]),
        'median_deg_registered': median([p[2] for p in reg]),
        'wrong_gt25cm_or_gt10deg': sum(1 for p in reg if p[1] > 25 or p[2] > 10),
    }
    print(json.dumps(res, indent=1))
    if a.json:
        with open(a.json, 'w') as f:
            json.dump(res, f, indent=1)
    if a.per_frame:
        with open(a.per_frame, 'w') as f:
            f.write('# name t_err_cm r_err_deg registered\n')
            for n, t, r, ok in per:
                f.write('%s %.4f %.4f %d\n' % (n, t, r, int(ok)))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sp = p.add_subparsers(dest='cmd', required=True)
    s = sp.add_parser('lists')
    s.add_argument('--data', required=True)
    s.add_argument('--train-split', required=True)
    s.add_argument('--test-split', required=True)
    s.add_argument('--out', required=True)
    s.set_defaults(f=cmd_lists)
    s = sp.add_parser('known-model')
    s.add_argument('--data', required=True)
    s.add_argument('--db', required=True)
    s.add_argument('--train-list', required=True)
    s.add_argument('--params', required=True, help='fx,fy,cx,cy of the PINHOLE camera')
    s.add_argument('--out', required=True)
    s.set_defaults(f=cmd_known_model)
    s = sp.add_parser('pose-pairs')
    s.add_argument('--data', required=True)
    s.add_argument('--from', dest='frm', required=True)
    s.add_argument('--to', required=True)
    s.add_argument('--k', type=int, default=20)
    s.add_argument('--deg-per-m', type=float, default=30.0,
                   help='score = centre distance [m] + viewing angle [deg] / this')
    s.add_argument('--out', required=True)
    s.set_defaults(f=cmd_pose_pairs)
    s = sp.add_parser('retr-prep')
    s.add_argument('--db', required=True)
    s.add_argument('--queries', required=True)
    s.add_argument('--out', required=True)
    s.set_defaults(f=cmd_retr_prep)
    s = sp.add_parser('retr-read')
    s.add_argument('--rdb', required=True)
    s.add_argument('--queries', required=True)
    s.add_argument('--num', type=int, default=20)
    s.add_argument('--pairs', required=True)
    s.set_defaults(f=cmd_retr_read)
    s = sp.add_parser('check-map')
    s.add_argument('--data', required=True)
    s.add_argument('--model', required=True)
    s.add_argument('--train-list', required=True)
    s.add_argument('--json')
    s.set_defaults(f=cmd_check_map)
    s = sp.add_parser('eval')
    s.add_argument('--data', required=True)
    s.add_argument('--model', required=True)
    s.add_argument('--test-list', required=True)
    s.add_argument('--json')
    s.add_argument('--per-frame')
    s.set_defaults(f=cmd_eval)
    a = p.parse_args()
    a.f(a)


if __name__ == '__main__':
    main()
