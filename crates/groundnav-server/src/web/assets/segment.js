// groundnav: try POST /v1/segment with a dropped image; shows the overlay the API returns
// (?overlay=1) and the JSON answer's ground fraction and time.
"use strict";

const $ = (id) => document.getElementById(id);
const token = () => sessionStorage.getItem("groundnav-token") || "";

$("token-form").addEventListener("submit", (e) => {
  e.preventDefault();
  sessionStorage.setItem("groundnav-token", $("token").value);
  $("token-form").hidden = true;
  if (last) segment(last);
});

let last = null;

async function post(file, query, accept) {
  const headers = { "Content-Type": file.type || "image/jpeg", Accept: accept };
  if (token()) headers.Authorization = "Bearer " + token();
  const r = await fetch("/v1/segment" + query, { method: "POST", headers, body: file });
  if (r.status === 401) {
    $("token-form").hidden = false;
    throw new Error("the server needs its token");
  }
  if (!r.ok) {
    const e = await r.json().catch(() => ({}));
    throw new Error(r.status + " " + (e.code || "") + ": " + (e.message || ""));
  }
  return r;
}

async function segment(file) {
  last = file;
  $("status").textContent = "segmenting " + file.name + "…";
  try {
    const overlay = await (await post(file, "?overlay=1", "image/jpeg")).blob();
    const img = $("overlay");
    if (img.src) URL.revokeObjectURL(img.src);
    img.src = URL.createObjectURL(overlay);
    const j = await (await post(file, "", "application/json")).json();
    const result = $("result");
    result.textContent =
      j.width + " × " + j.height + " px, floor " + (100 * j.ground_fraction).toFixed(1) + " %, " +
      j.timings_ms.stages.total_ms.toFixed(0) + " ms, models " + j.model_version;
    result.dataset.groundFraction = String(j.ground_fraction);
    $("status").textContent = "done: " + file.name;
  } catch (e) {
    $("status").textContent = e.message;
  }
}

const drop = $("drop");
drop.addEventListener("dragover", (e) => {
  e.preventDefault();
  drop.classList.add("over");
});
drop.addEventListener("dragleave", () => drop.classList.remove("over"));
drop.addEventListener("drop", (e) => {
  e.preventDefault();
  drop.classList.remove("over");
  const file = e.dataTransfer.files[0];
  if (file) segment(file);
});
$("file").addEventListener("change", (e) => {
  const file = e.target.files[0];
  if (file) segment(file);
});
