import { test } from "node:test";
import assert from "node:assert/strict";
import { typing } from "../js/ui/transport.js";

const input = (type) => ({ tagName: "INPUT", type });

test("the transport keys leave a field alone only while typing in it", () => {
  for (const t of ["text", "number", "search"]) assert.equal(typing(input(t), " "), true, t);
  for (const tag of ["TEXTAREA", "SELECT"]) assert.equal(typing({ tagName: tag }, " "), true, tag);
  assert.equal(typing({ tagName: "DIV", isContentEditable: true }, " "), true);
  // a focused button, checkbox or the page itself: Space and → go to the transport
  for (const el of [{ tagName: "BUTTON" }, input("checkbox"), input("radio"), { tagName: "BODY" }]) {
    assert.equal(typing(el, " "), false, el.tagName + (el.type || ""));
    assert.equal(typing(el, "ArrowRight"), false);
  }
  // a slider keeps its arrows, not Space
  assert.equal(typing(input("range"), "ArrowRight"), true);
  assert.equal(typing(input("range"), " "), false);
  assert.equal(typing(null, " "), false);
});
