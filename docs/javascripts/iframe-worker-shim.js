// Search from file:// (a copy of site/ opened without a server).
//
// Material's search runs in a Web Worker, and Chromium refuses to start a
// Worker from a file: URL. Over http(s) this file does nothing. From file://
// it replaces window.Worker by a small stand-in that runs the worker script
// in a hidden, same-origin iframe: the script's postMessage() reaches the
// page as a "message" event, and the page's postMessage() reaches the script
// as one. Material's English search worker needs nothing more (no
// importScripts). The offline plugin loads the search index itself as
// search/search_index.js, so nothing is fetched. Written for this site.
(function () {
  "use strict";
  if (window.location.protocol !== "file:") return;

  class FrameWorker extends EventTarget {
    constructor(url) {
      super();
      this.onmessage = null;
      this.onerror = null;
      this._queue = [];
      this._ready = false;
      const frame = document.createElement("iframe");
      frame.hidden = true;
      frame.setAttribute("aria-hidden", "true");
      frame.tabIndex = -1;
      (document.body || document.documentElement).appendChild(frame);
      this._frame = frame;
      const win = frame.contentWindow;
      win.postMessage = (data) => { setTimeout(() => this._emit("message", data), 0); };
      win.importScripts = () => {
        throw new Error("importScripts is not available when the site is opened from file://");
      };
      const script = win.document.createElement("script");
      script.src = new URL(url, window.location.href).href;
      script.onload = () => {
        this._ready = true;
        for (const data of this._queue.splice(0)) this._deliver(data);
      };
      script.onerror = () => this._emit("error", null);
      win.document.head.appendChild(script);
      this._win = win;
    }

    postMessage(data) {
      if (this._ready) this._deliver(data); else this._queue.push(data);
    }

    terminate() {
      this._frame.remove();
    }

    _deliver(data) {
      const win = this._win;
      win.dispatchEvent(new win.MessageEvent("message", { data }));
    }

    _emit(type, data) {
      const event = type === "message" ? new MessageEvent("message", { data }) : new Event("error");
      const handler = type === "message" ? this.onmessage : this.onerror;
      if (typeof handler === "function") handler.call(this, event);
      this.dispatchEvent(event);
    }
  }

  window.Worker = FrameWorker;
})();
