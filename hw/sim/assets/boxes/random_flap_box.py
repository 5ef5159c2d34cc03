"""Random flap boxes for the boxes example (--box FILE): a rectangle with a
flap on most sides (3-7 cm deep, 40-85% of the side, some flush with a
corner), as boxmodel/tests/propose.rs generates them.

    python3 random_flap_box.py OUT_DIR SEED [SEED ...]

writes OUT_DIR/box<SEED>.json. flaps_a.json and flaps_b.json are seeds 104
and 106."""
import json, random, math, sys, pathlib
def box(seed):
    r = random.Random(seed)
    hw, hh = r.uniform(0.06, 0.11), r.uniform(0.05, 0.08)
    corners = [(-hw,-hh),(hw,-hh),(hw,hh),(-hw,hh)]
    outline, hinges, flaps = [], [], 0
    for s in range(4):
        a, b = corners[s], corners[(s+1)%4]
        outline.append(list(a))
        want = r.random() < 0.8 or (s == 3 and flaps == 0)
        if not want: continue
        flaps += 1
        ln = math.dist(a, b); al = ((b[0]-a[0])/ln, (b[1]-a[1])/ln); out = (al[1], -al[0])
        width = r.uniform(0.4, 0.85)*ln
        flush = r.random() < 0.3
        off = 0.0 if flush else r.uniform(0.1, 0.9)*(ln-width)
        depth = r.uniform(0.03, 0.07)
        p = (a[0]+al[0]*off, a[1]+al[1]*off); q = (a[0]+al[0]*(off+width), a[1]+al[1]*(off+width))
        inset = r.uniform(0, 0.01)
        if off > 0: outline.append(list(p))
        i0 = 0.0 if flush else inset
        outline.append([p[0]+out[0]*depth+al[0]*i0, p[1]+out[1]*depth+al[1]*i0])
        outline.append([q[0]+out[0]*depth-al[0]*inset, q[1]+out[1]*depth-al[1]*inset])
        outline.append(list(q))
        hinges.append({"a": list(p), "b": list(q)})
    front = [0.15,0.15,0.15]; front[r.randrange(3)] = r.uniform(0.45, 0.7)
    return {"name": f"random box {seed}", "outline": outline, "hinges": hinges,
            "front_colour": front, "back_colour": [0.46,0.37,0.26], "texture_seed": seed}
if __name__ == "__main__":
    out = pathlib.Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    for s in map(int, sys.argv[2:]):
        (out / f"box{s}.json").write_text(json.dumps(box(s), indent=1))
