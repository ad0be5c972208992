// Numbers and times as the pages show them.

// v to d significant digits without trailing zeros ("1.5", "0.000123"); not a number: as text.
export function sig(v, d = 4) { return typeof v === "number" ? +v.toPrecision(d) + "" : String(v); }

// v to d significant digits, "—" for anything that is not a finite number.
export function sigOrDash(v, d = 4) {
  return typeof v === "number" && isFinite(v) ? Number(v.toPrecision(d)).toString() : "—";
}

// v with d decimals, "—" when it is not a number.
export function fixed(v, d = 3) { return typeof v === "number" ? v.toFixed(d) : "—"; }

// A Unix time (s) as "YYYY-MM-DD hh:mm:ss" in the browser's time zone.
export function when(unix) {
  const d = new Date(unix * 1000);
  return d.toLocaleDateString("en-CA") + " " + d.toTimeString().slice(0, 8);
}

// A Unix time (s) as the browser's local clock time.
export function clock(unix) { return new Date(unix * 1000).toLocaleTimeString(); }
