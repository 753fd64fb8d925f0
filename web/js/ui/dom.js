// DOM building for the teach panels: elements from a tag, properties and children (text via textContent).

/** createElement with properties (className, textContent, id, title…) and children. */
export function h(tag, props = {}, ...kids) {
  const e = Object.assign(document.createElement(tag), props);
  e.append(...kids.filter((k) => k !== null && k !== undefined && k !== false));
  return e;
}

/** A labelled form control (the label's text set as text). */
export function labelled(text, control) {
  return h("label", { className: "teach-field" }, h("span", { textContent: text }), control);
}

/** Offer a Blob as a download named `name`. */
export function saveBlob(blob, name) {
  const a = h("a", { href: URL.createObjectURL(blob), download: name });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}
