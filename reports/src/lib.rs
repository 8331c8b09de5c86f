//! `rled-reports`: figures and the HTML report (issue 5).
