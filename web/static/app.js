// RobOTA pages work without this file. It only adds: live job progress without a page reload,
// a print button on the report, a confirmation before revoking a robot, and focus on the first
// field to correct.
(function () {
  "use strict";

  // The job page's words and local times come with the poll (`/jobs/{id}/progress`), so a job
  // that finishes while the page is open shows its outcome as a reload would.
  function updateJob(el, job) {
    const pct = job.percent;
    el.querySelectorAll("[data-field]").forEach(function (f) {
      const v = job[f.dataset.field];
      if (v !== undefined && v !== null) {
        f.textContent = f.dataset.field === "model_version" ? "v" + v : v;
        f.hidden = false;
      }
    });
    const bar = el.querySelector(".progress");
    if (bar) {
      bar.setAttribute("aria-valuenow", String(pct));
      bar.firstElementChild.style.width = pct + "%";
    }
    return job.state === "queued" || job.state === "running";
  }

  function poll(el) {
    fetch("/jobs/" + encodeURIComponent(el.dataset.job) + "/progress", {
      credentials: "same-origin", headers: { Accept: "application/json" },
    })
      .then(function (r) { return r.ok ? r.json() : Promise.reject(r.status); })
      .then(function (job) {
        if (updateJob(el, job)) setTimeout(function () { poll(el); }, 1500);
        else {
          el.removeAttribute("data-live");
          el.querySelectorAll("[data-live-note]").forEach(function (n) { n.remove(); });
        }
      })
      .catch(function () { setTimeout(function () { poll(el); }, 5000); });
  }

  document.addEventListener("DOMContentLoaded", function () {
    document.querySelectorAll("[data-job][data-live]").forEach(poll);
    document.querySelectorAll("[data-print]").forEach(function (b) {
      b.hidden = false;
      b.addEventListener("click", function () { window.print(); });
    });
    // After a refused form the cursor goes to the first field to correct (the page marks it
    // `autofocus` as well; this covers a page shown from the back/forward cache).
    const bad = document.querySelector("form [autofocus]");
    if (bad && document.activeElement !== bad) bad.focus();
    document.querySelectorAll("form[data-confirm]").forEach(function (f) {
      f.addEventListener("submit", function (e) {
        if (!window.confirm(f.dataset.confirm)) e.preventDefault();
      });
    });
  });
})();
