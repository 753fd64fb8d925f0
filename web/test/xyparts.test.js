import { test } from "node:test";
import assert from "node:assert/strict";
import { polyline, polylinePath, markers } from "../js/charts/xyparts.js";

// A Path2D stand-in that records its calls; a chart whose value-to-pixel map is the identity.
class Recorder {
  constructor() {
    this.calls = [];
  }
  moveTo(x, y) {
    this.calls.push(["M", x, y]);
  }
  lineTo(x, y) {
    this.calls.push(["L", x, y]);
  }
  arc(x, y, r) {
    this.calls.push(["A", x, y, r]);
  }
}
globalThis.Path2D = Recorder;
globalThis.devicePixelRatio = 2;
const chart = (xs, ys) => ({ data: [null, [xs, ys]], valToPos: (v) => v });

test("polyline draws every finite point and breaks at NaN", () => {
  const { stroke } = polyline(chart([0, 0.1, NaN, 2, 3], [0, 0, 1, 2, 3]), 1);
  assert.deepEqual(stroke.calls, [["M", 0, 0], ["L", 0.1, 0], ["M", 2, 2], ["L", 3, 3]]);
});

test("a merging polyline skips points within the step but keeps the last", () => {
  const { stroke } = polylinePath(0.6)(chart([0, 0.2, 0.4, 1, 1.1], [0, 0, 0, 0, 0]), 1);
  assert.deepEqual(stroke.calls, [["M", 0, 0], ["L", 1, 0], ["L", 1.1, 0]]);
});

test("markers are discs in device pixels, rings when hollow", () => {
  const disc = markers(5)(chart([1, NaN], [2, 0]), 1);
  assert.deepEqual(disc.stroke.calls, [["M", 11, 2], ["A", 1, 2, 10]]);
  assert.equal(disc.fill, disc.stroke);
  assert.equal(markers(5, true)(chart([1], [2]), 1).fill, null);
});
