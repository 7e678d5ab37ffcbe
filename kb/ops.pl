:- module(kb_ops,
          [ op(990, fx,  to_obtain),   % to_obtain Goals when Conditions do Actions
            op(980, xfx, when),
            op(970, xfx, do),
            op(990, fx,  if),          % if Data then Conclusion  /  if C then A else B
            op(980, xfx, then),
            op(970, xfx, else),
            op(900, fy,  not)          % not FingerTouchSensorTriggered
          ]).

/** <module> The operators of Reprise's rule language

The paper writes its rules as

    to obtain G.. when S.. do R..          (recovery rules)
    if D.. then C                          (sensor rules)
    if C then ADD .. DEL ..                (conditional postconditions)

These operators let the knowledge base be written the same way, as plain
Prolog terms:

    ?- X = (to_obtain [object_held] when [clear_hand] do [open_hand(0.08)]),
       X = to_obtain(when(G, do(S, R))).
    G = [object_held], S = [clear_hand], R = [open_hand(0.08)].

All priorities are below 999, so a whole rule fits as one argument of
recovery_rule/2 or sensor_rule/2. Rule text from users is read with these
operators and no others (see kb_rulebase): read and written with
`module(kb_ops)`.
*/
