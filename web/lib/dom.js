// Small DOM helpers of the pages (no innerHTML anywhere: text goes in as textContent).

export const $ = (id) => document.getElementById(id);

// A new element: properties from attrs (className, id, type, …), text as its textContent.
export function el(tag, attrs = {}, text = "") {
  const e = document.createElement(tag);
  Object.assign(e, attrs);
  if (text) e.textContent = text;
  return e;
}

// Fill a <dl> with [term, value] rows.
export function fillSummary(dl, rows) {
  dl.replaceChildren(...rows.flatMap(([k, v]) => [el("dt", {}, k), el("dd", {}, v)]));
}

// Append a <td> with text to a table row.
export function cell(tr, text) {
  const td = document.createElement("td");
  td.textContent = text;
  tr.appendChild(td);
  return td;
}
