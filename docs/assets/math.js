// The math of the pages: pymdownx.arithmatex (generic mode) wraps each formula in
// \( ... \) or \[ ... \], in a span or div of class "arithmatex"; KaTeX (vendored in
// assets/katex/: no network) renders those elements, and only those, on every page.
document$.subscribe(({ body }) => {
  for (const element of body.querySelectorAll(".arithmatex")) {
    renderMathInElement(element, {
      delimiters: [
        { left: "\\(", right: "\\)", display: false },
        { left: "\\[", right: "\\]", display: true },
      ],
      throwOnError: false,  // a formula KaTeX cannot parse shows in red, the page still renders
    });
  }
});
